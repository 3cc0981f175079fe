#pragma once
// Pull-push hole filling (Gortler et al., "The Lumigraph", SIGGRAPH 1996, section 3.4.1): the
// non-learned baseline of docs/design.md section 9.4 and the smooth continuation the network fill
// is corrected with.

#include <opencv2/core/mat.hpp>

namespace geomr {

struct PullPushOptions {
  /// Treat the image as an equirectangular panorama whose left and right edges meet (docs/design.md
  /// section 1): the pyramid filters wrap around horizontally. Rows are always clamped at the
  /// poles.
  bool wrapHorizontal = true;
};

/// Fills the unknown pixels of `image` from the known ones by a normalised weighted pyramid.
///
/// `image`: CV_32FC1..CV_32FC4, any values (linear radiance, a tone-mapped value, a residual);
/// values where the weight is 0 are never read, so they may be NaN.
/// `weights`: same size, CV_32FC1 in [0, 1] (1 = known, 0 = hole, between = partly trusted) or
/// CV_8UC1 (non-zero = known).
///
/// Pull: each coarser level averages 2x2 blocks weighted by w, c' = sum(w c) / sum(w), with the
/// weight w' = min(1, sum(w)) (the Lumigraph normalisation: a block is fully trusted as soon as
/// it holds one known pixel's worth of weight). Push: from coarse to fine,
/// c = w c + (1 - w) bilinear(c_coarse). So known pixels (w = 1) come back bit-exact, holes get a
/// smooth, normalised blend of the nearest known content, and a linear function is continued
/// almost linearly. Throws PreconditionError on empty input, mismatched sizes or types, or when
/// no weight is positive.
cv::Mat pullPushFill(const cv::Mat& image, const cv::Mat& weights,
                     const PullPushOptions& options = {});

}  // namespace geomr
