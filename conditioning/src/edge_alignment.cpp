#include "geomr/conditioning/edge_alignment.hpp"

#include <limits>

#include <opencv2/imgproc.hpp>

#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {
using Def = EdgeAlignmentDefinition;
}  // namespace

cv::Mat occludingContours(const cv::Mat& depth) {
  requireImage(depth, CV_32FC1, "occluding contours", "the depth (metres)");
  cv::Mat contours(depth.size(), CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    const float* up = y > 0 ? depth.ptr<float>(y - 1) : nullptr;
    const float* down = y + 1 < depth.rows ? depth.ptr<float>(y + 1) : nullptr;
    unsigned char* out = contours.ptr<unsigned char>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const float z = row[x];
      if (!(z > 0.0f)) continue;
      const bool jump = (x > 0 && isOccludingJump(z, row[x - 1])) ||
                        (x + 1 < depth.cols && isOccludingJump(z, row[x + 1])) ||
                        (up && isOccludingJump(z, up[x])) || (down && isOccludingJump(z, down[x]));
      if (jump) out[x] = 255;
    }
  }
  return contours;
}

cv::Mat colorEdgeDistance(const cv::Mat& colorRgb) {
  requireImage(colorRgb, CV_8UC3, "colour edges", "the colour (RGB)");
  cv::Mat grey, edges, distance;
  cv::cvtColor(colorRgb, grey, cv::COLOR_RGB2GRAY);
  cv::GaussianBlur(grey, grey, cv::Size(Def::kBlurSize, Def::kBlurSize), 0.0);
  cv::Canny(grey, edges, Def::kCannyLow, Def::kCannyHigh);
  if (cv::countNonZero(edges) == 0) {
    return cv::Mat(colorRgb.size(), CV_32FC1, cv::Scalar(Def::kMaxDistancePx));
  }
  cv::distanceTransform(edges == 0, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return cv::min(distance, Def::kMaxDistancePx);
}

EdgeAlignment contourAlignment(const cv::Mat& contours, const cv::Mat& edgeDistance) {
  requireImage(contours, CV_8UC1, "edge alignment", "the contour mask");
  requireImage(edgeDistance, CV_32FC1, contours.size(), "edge alignment",
               "the edge distance (of the contour mask's size)");
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < contours.rows; ++y) {
    const unsigned char* c = contours.ptr<unsigned char>(y);
    const float* d = edgeDistance.ptr<float>(y);
    for (int x = 0; x < contours.cols; ++x) {
      if (c[x] == 0) continue;
      sum += d[x];
      ++n;
    }
  }
  return {n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN(), n};
}

EdgeAlignment measureEdgeAlignment(const cv::Mat& depth, const cv::Mat& colorRgb) {
  requireImage(depth, CV_32FC1, "edge alignment", "the depth (metres)");
  requireImage(colorRgb, CV_8UC3, depth.size(), "edge alignment",
               "the colour (of the depth's size)");
  return contourAlignment(occludingContours(depth), colorEdgeDistance(colorRgb));
}

}  // namespace geomr
