#pragma once

#include <memory>

#include <opencv2/core/mat.hpp>

namespace geomr {

/// Options of the guided image filter (He, Sun, Tang, TPAMI 2013; fast variant He and Sun 2015).
struct GuidedFilterOptions {
  int radius = 8;  ///< box window radius r in pixels (window (2r+1)^2), at full resolution
  /// Regulariser eps, in squared guide units: squared metres for a depth guide (self-guided depth),
  /// squared intensity for a grey guide scaled to [0, 1].
  double eps = 1e-4;
  /// Subsampling s of the fast guided filter: a and b are computed at 1/s resolution with radius
  /// r/s and upsampled bilinearly. 1 = the exact filter.
  int subsample = 1;

  /// Throws PreconditionError unless radius >= 1, eps > 0 (finite), subsample >= 1 and
  /// radius / subsample >= 1.
  void validate() const;
};

/// The guided filter of He et al.: q = mean(a) * I + mean(b), a = cov(I, p) / (var(I) + eps),
/// b = mean(p) - a mean(I), every mean a (2r+1)^2 box mean computed in O(N) independent of r.
///
/// Invalid input pixels take no part: every box mean is a normalised sum over the valid pixels of
/// the window only. Without a mask, valid means finite and > 0; with `validMask`, valid means
/// mask != 0 and finite (0 and negative values then count). Pixels whose guide value is not
/// finite are invalid too. Output pixels that were invalid in the input are 0 (the filter smooths,
/// it does not fill holes). With the exact filter, a valid pixel whose window holds no other valid
/// pixel keeps its input value; the fast variant (subsample > 1) has no such rule.
///
/// The guide is CV_32FC1 (depth in metres, or grey) or CV_8UC1 / CV_8UC3 (RGB, converted to grey
/// (0.299 R + 0.587 G + 0.114 B) / 255 in [0, 1]; pass BGR images converted to RGB). The input is
/// CV_32FC1 (depth in metres, 0 invalid), of the guide's size. Construction converts the guide to
/// float once, so one GuidedFilter can filter several inputs with the same guide (every other box
/// statistic depends on the input's validity). Scratch memory is kept per thread, so a call
/// allocates only its output.
class GuidedFilter {
 public:
  GuidedFilter(const cv::Mat& guide, const GuidedFilterOptions& options);
  ~GuidedFilter();
  GuidedFilter(GuidedFilter&&) noexcept;
  GuidedFilter& operator=(GuidedFilter&&) noexcept;

  /// Filters `input` (CV_32FC1). `validMask` (CV_8UC1, optional) marks valid input pixels;
  /// without it, input > 0 is valid. Returns CV_32FC1 of the input's size.
  cv::Mat filter(const cv::Mat& input, const cv::Mat& validMask = cv::Mat()) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

/// Self-guided (guide empty: the input is its own guide) or guided filtering in one call.
cv::Mat guidedFilter(const cv::Mat& input, const cv::Mat& guide, const GuidedFilterOptions& options,
                     const cv::Mat& validMask = cv::Mat());

}  // namespace geomr
