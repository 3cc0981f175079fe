#pragma once
// Private helpers shared by the normal estimators.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"

namespace geomr::detail {

/// Throws as estimateNormals() documents for a depth image and intrinsics it cannot use; `who`
/// starts the message.
void checkNormalInput(const cv::Mat& depth, const CameraIntrinsics& k, const char* who);

/// A normal as a pixel of a CV_32FC3 normal image.
inline cv::Vec3f normalPixel(const Eigen::Vector3d& n) {
  return cv::Vec3f(static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()));
}

}  // namespace geomr::detail
