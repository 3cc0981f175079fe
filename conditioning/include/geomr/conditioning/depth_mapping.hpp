#pragma once

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// Per-pixel state of depth mapped into the colour frame (CV_8UC1 values).
enum DepthLabel : unsigned char {
  kDepthOutside = 0,    ///< outside the depth camera's field of view (unknown border)
  kDepthHole = 32,      ///< inside the field of view, but the sensor measured nothing there
  kDepthShadow = 64,    ///< depth shadow beside a foreground edge (seen by colour, not by depth)
  kDepthFilled = 128,   ///< filled by hole filling (not measured)
  kDepthMeasured = 255  ///< a measured depth value
};

/// Options of mapDepthToColor().
struct DepthMappingOptions {
  /// Splat each depth pixel over the colour pixels its footprint covers (a 2 x 2 quad to the
  /// next pixel) so that upsampling to a finer colour grid leaves no cracks.
  bool splat = true;
  /// A depth step larger than `shadowJumpBase + shadowJumpPerMetre * z` (metres) between two
  /// neighbouring depth pixels is an edge; unmapped colour pixels between its two sides are
  /// depth shadow.
  float shadowJumpBase = 0.02f;
  float shadowJumpPerMetre = 0.04f;

  void validate() const;  ///< throws PreconditionError on negative thresholds
};

/// Depth in the colour camera's pixel grid.
struct MappedDepth {
  cv::Mat depth;  ///< CV_32FC1, metres along the colour camera's optical axis, 0 invalid
  cv::Mat label;  ///< CV_8UC1 DepthLabel per colour pixel
};

/// Maps depth into the colour frame (docs/design.md section 3 step 1): each valid depth pixel is
/// back-projected with the depth intrinsics (undistorting where they have distortion), moved by
/// depthToColor, and projected with the colour intrinsics (distorting where given); the nearest
/// depth wins per colour pixel (z-buffer). Unmapped colour pixels are invalid and labelled outside,
/// hole or shadow.
///
/// The depth field of view in the colour image is the depth image's outline projected at the
/// frame's median valid depth (at infinity when no depth is valid). A depth shadow is an unmapped
/// pixel on the segment between the two sides of a depth jump, including jumps across up to 48
/// invalid raw pixels (the sensor's own shadow). For unmapped pixels shadow beats outside, which
/// beats hole. Per-pixel rays of the depth camera are cached (a few intrinsics), so the first
/// call with a distorted camera is slower.
///
/// `depth`: CV_32FC1 metres (0 invalid) of the size of `depthIntrinsics`. Throws InputError when
/// the intrinsics are invalid or depthToColor is not finite; PreconditionError when the depth is
/// empty or of the wrong type or size, and for invalid options.
MappedDepth mapDepthToColor(const cv::Mat& depth, const CameraIntrinsics& depthIntrinsics,
                            const CameraIntrinsics& colorIntrinsics,
                            const RigidTransform& depthToColor,
                            const DepthMappingOptions& options = {});

/// The largest rectangle symmetric about the image centre (its own margin horizontally and
/// vertically) inside which at least `minCoverage` of the pixels lie in the depth camera's field
/// of view (label != kDepthOutside): the common valid field of view of colour and depth to crop
/// to (docs/design.md section 3 step 2). Throws InputError when no rectangle of at least 16 x 16
/// pixels qualifies; PreconditionError when `label` is not a non-empty CV_8UC1 image or
/// minCoverage is outside [0, 1].
cv::Rect commonFieldOfView(const cv::Mat& label, double minCoverage = 0.98);

}  // namespace geomr
