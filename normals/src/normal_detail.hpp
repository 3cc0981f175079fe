#pragma once
// Private helpers shared by the normal estimators.

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"

namespace geomr::detail {

/// Throws as estimateNormals() documents for a depth image and intrinsics it cannot use; `who`
/// starts the message.
void checkNormalInput(const cv::Mat& depth, const CameraIntrinsics& k, const char* who);

}  // namespace geomr::detail
