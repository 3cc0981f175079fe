#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace geomr {

/// Colour-maps depth (CV_32FC1 metres, 0 invalid) to CV_8UC3 RGB with the Turbo map over
/// [nearMetres, farMetres]; invalid pixels are black.
cv::Mat colorizeDepth(const cv::Mat& depthMetres, float nearMetres, float farMetres);

/// One tile of a contact sheet: an RGB image (CV_8UC3) and a caption.
struct ContactTile {
  cv::Mat image;
  std::string caption;
};

/// Lays tiles out on a grid of `columns`, each scaled to `tileWidth` pixels wide (aspect kept) with
/// its caption underneath. Returns CV_8UC3 RGB.
cv::Mat makeContactSheet(const std::vector<ContactTile>& tiles, int columns, int tileWidth);

}  // namespace geomr
