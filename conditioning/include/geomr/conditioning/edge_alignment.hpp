#pragma once

#include <opencv2/core/mat.hpp>

#include "geomr/conditioning/depth_mapping.hpp"

namespace geomr {

/// How well depth discontinuities line up with colour edges.
struct EdgeAlignment {
  double meanDistancePx =
      0.0;             ///< mean distance (pixels) from depth edges to the nearest colour edge
  int edgePixels = 0;  ///< depth-edge pixels measured
};

/// Measures the alignment of depth and colour in one pixel grid (docs/design.md section 3 step 1's
/// check): colour edges are Canny edges of the blurred grey image (thresholds 30 / 90); depth edges
/// are the near side of each discontinuity, a valid pixel with a 4-neighbour farther by more than
/// the mapping's edge threshold, or with an invalid 4-neighbour and a farther pixel within 3 px
/// (mapping leaves a shadow gap between the two sides). Pixels within 8 px of the border are
/// ignored. `depth`: CV_32FC1 metres (0 invalid); `colorRgb`: CV_8UC3 of the same size. Throws
/// PreconditionError on other types or sizes; meanDistancePx is infinite when there is no depth
/// edge.
EdgeAlignment measureEdgeAlignment(const cv::Mat& depth, const cv::Mat& colorRgb,
                                   const DepthMappingOptions& thresholds = {});

}  // namespace geomr
