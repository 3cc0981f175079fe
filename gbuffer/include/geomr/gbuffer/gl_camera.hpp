#pragma once
// The one place where GeoMR's OpenCV camera frame meets OpenGL clip space (docs/design.md section
// 1).

#include <Eigen/Core>

#include "geomr/core/camera.hpp"

namespace geomr {

/// Near and far clip distances of the G-Buffer camera, metres along the optical axis.
struct ClipRange {
  float nearZ = 0.05f;
  float farZ = 20.0f;
};

/// The 4 x 4 matrix from the OpenCV camera frame (x right, y down, z forward, metres) to GL clip
/// coordinates: GL eye coordinates are (x, -y, -z) (the y and z flip), followed by the
/// perspective of the pinhole `k` (no distortion), set up so that image pixel (u, v), with row 0
/// at the top and centres at integer coordinates, lands at window position (u + 0.5, v + 0.5).
/// Window row v therefore is image row v: cv::Mat images upload to textures and glReadPixels
/// results come back with no vertical flip. Window depth follows GL's default [-1, 1] -> [0, 1].
/// The window y axis points down the image, so triangle winding appears mirrored: GeoMR draws
/// without face culling.
Eigen::Matrix4f clipFromCamera(const CameraIntrinsics& k, const ClipRange& range = {});

/// The same projection for a virtual pinhole camera looking along +z of `lightFrame`-style
/// frames (spot-light shadow maps): square image of `size` pixels and full field of view `fov`
/// (radians).
Eigen::Matrix4f clipFromPinhole(int size, float fov, const ClipRange& range);

}  // namespace geomr
