#include "visualize.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

cv::Mat colorizeDepth(const cv::Mat& depth, float nearMetres, float farMetres) {
  requireImage(depth, CV_32FC1, "colorizeDepth", "the depth");
  if (!(farMetres > nearMetres)) throw PreconditionError("colorizeDepth: far must exceed near");
  cv::Mat scaled;
  depth.convertTo(scaled, CV_8U, 255.0 / (farMetres - nearMetres),
                  -255.0 * nearMetres / (farMetres - nearMetres));
  cv::Mat bgr;
  cv::applyColorMap(scaled, bgr, cv::COLORMAP_TURBO);
  bgr.setTo(cv::Scalar::all(0), depth <= 0.0f);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat makeContactSheet(const std::vector<ContactTile>& tiles, int columns, int tileWidth) {
  if (tiles.empty() || columns <= 0 || tileWidth <= 0) {
    throw PreconditionError("makeContactSheet: needs tiles, columns > 0 and tileWidth > 0");
  }
  constexpr int kCaption = 22, kGap = 4;
  int tileHeight = 0;
  for (const auto& t : tiles) {
    requireImage(t.image, CV_8UC3, "makeContactSheet", "a tile");
    tileHeight = std::max(tileHeight, t.image.rows * tileWidth / t.image.cols);
  }
  const int rows = (static_cast<int>(tiles.size()) + columns - 1) / columns;
  cv::Mat sheet(rows * (tileHeight + kCaption + kGap) + kGap, columns * (tileWidth + kGap) + kGap,
                CV_8UC3, cv::Scalar::all(32));
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    const int x = kGap + static_cast<int>(i % columns) * (tileWidth + kGap);
    const int y = kGap + static_cast<int>(i / columns) * (tileHeight + kCaption + kGap);
    cv::Mat resized;
    cv::resize(tiles[i].image, resized,
               cv::Size(tileWidth, tiles[i].image.rows * tileWidth / tiles[i].image.cols), 0, 0,
               cv::INTER_AREA);
    resized.copyTo(sheet(cv::Rect(x, y, resized.cols, resized.rows)));
    cv::putText(sheet, tiles[i].caption, cv::Point(x + 2, y + tileHeight + 16),
                cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar::all(230), 1, cv::LINE_AA);
  }
  return sheet;
}

}  // namespace geomr
