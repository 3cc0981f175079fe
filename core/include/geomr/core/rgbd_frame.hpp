#pragma once

#include <cstddef>
#include <optional>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// One RGB-D frame as every GeoMR source delivers it.
///
/// - `color`: CV_8UC3 in RGB order (converted from OpenCV's BGR once, when read).
/// - `depth`: CV_32FC1, metres along the depth camera's optical axis, in the depth camera's pixel
///   grid; 0 marks an invalid pixel (never NaN). Empty for colour-only sources.
/// - `depthToColor` maps depth-camera points into the colour camera frame (identity for
///   registered sources, where `depthIntrinsics == colorIntrinsics`).
/// - `cameraToWorld`: pose of the depth camera (what the TSDF integrates and trajectories hold),
///   if the source has one for this frame; the colour camera's pose is
///   cameraToWorld * depthToColor^-1, the same for registered sources (docs/design.md section 5,
///   "Tracking").
struct RgbdFrame {
  std::size_t index = 0;   ///< position in the source, 0-based
  double timestamp = 0.0;  ///< seconds (source clock; frame index / 30 where none is stored)
  cv::Mat color;
  cv::Mat depth;
  CameraIntrinsics colorIntrinsics;
  CameraIntrinsics depthIntrinsics;
  RigidTransform depthToColor;
  std::optional<RigidTransform> cameraToWorld;

  bool hasDepth() const { return !depth.empty(); }
  /// The colour camera's camera-to-world pose, cameraToWorld * depthToColor^-1 (nullopt without
  /// a pose).
  std::optional<RigidTransform> colorCameraToWorld() const {
    if (!cameraToWorld) return std::nullopt;
    return *cameraToWorld * depthToColor.inverse();
  }
  /// Share of depth pixels that are valid (> 0), 0 when there is no depth.
  double validDepthFraction() const;
};

}  // namespace geomr
