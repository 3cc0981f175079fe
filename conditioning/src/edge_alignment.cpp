#include "geomr/conditioning/edge_alignment.hpp"

#include <limits>

#include <opencv2/imgproc.hpp>

#include "geomr/core/image_contract.hpp"

namespace geomr {

EdgeAlignment measureEdgeAlignment(const cv::Mat& depth, const cv::Mat& colorRgb,
                                   const DepthMappingOptions& o) {
  requireImage(depth, CV_32FC1, "edge alignment", "the depth (metres)");
  requireImage(colorRgb, CV_8UC3, depth.size(), "edge alignment",
               "the colour (of the depth's size)");
  cv::Mat grey, edges, distance;
  cv::cvtColor(colorRgb, grey, cv::COLOR_RGB2GRAY);
  cv::GaussianBlur(grey, grey, cv::Size(5, 5), 1.0);
  cv::Canny(grey, edges, 30, 90);
  cv::distanceTransform(edges == 0, distance, cv::DIST_L2, 3);

  auto threshold = [&o](float z) { return o.shadowJumpBase + o.shadowJumpPerMetre * z; };
  cv::Mat farthest;
  cv::dilate(depth, farthest, cv::Mat::ones(7, 7, CV_8U));
  double sum = 0.0;
  int n = 0;
  for (int y = 8; y < depth.rows - 8; ++y) {
    for (int x = 8; x < depth.cols - 8; ++x) {
      const float z = depth.at<float>(y, x);
      if (z <= 0.0f) continue;
      bool edge = false;
      for (const cv::Point d :
           {cv::Point(1, 0), cv::Point(-1, 0), cv::Point(0, 1), cv::Point(0, -1)}) {
        const float zn = depth.at<float>(y + d.y, x + d.x);
        if ((zn > 0.0f && zn - z > threshold(z)) ||
            (zn <= 0.0f && farthest.at<float>(y, x) - z > threshold(z))) {
          edge = true;
        }
      }
      if (!edge) continue;
      sum += distance.at<float>(y, x);
      ++n;
    }
  }
  return {n > 0 ? sum / n : std::numeric_limits<double>::infinity(), n};
}

}  // namespace geomr
