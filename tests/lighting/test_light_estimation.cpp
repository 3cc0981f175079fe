// Main-light estimation against a synthetic Lambertian scene with a known light.

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/light_estimation.hpp"

namespace geomr {
namespace {

/// Normals of a hemisphere facing the camera plus a floor, camera colour rendered from
/// I = a + b max(0, n.l) through the camera response and sRGB, so the fit sees what a camera shows.
TEST(LightEstimation, RecoversDirectionAndBalanceOfASyntheticScene) {
  const int w = 160, h = 120;
  const Eigen::Vector3f l = Eigen::Vector3f(0.3f, -0.8f, -0.5f).normalized();  // towards light
  const float a = 0.08f, b = 0.35f;
  cv::Mat color(h, w, CV_8UC3), depth(h, w, CV_32FC1, cv::Scalar(1.0f)), normals(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float u = (x - 80.0f) / 50.0f, v = (y - 60.0f) / 50.0f;
      Eigen::Vector3f n;
      if (u * u + v * v < 1.0f) {
        n = Eigen::Vector3f(u, v, -std::sqrt(1.0f - u * u - v * v));  // sphere facing camera
      } else {
        n = Eigen::Vector3f(0.0f, -0.9f, -0.436f).normalized();  // floor-like plane
      }
      normals.at<cv::Vec3f>(y, x) = cv::Vec3f(n.x(), n.y(), n.z());
      const float radiance = a + b * std::max(0.0f, n.dot(l));
      const float display = linearToSrgb(CameraResponse{}.toDisplay(radiance));
      const auto c = static_cast<std::uint8_t>(std::lround(255.0f * display));
      color.at<cv::Vec3b>(y, x) = cv::Vec3b(c, c, c);
    }
  }
  LightEstimationOptions o;
  o.stride = 2;
  const auto e = estimateMainLight(color, depth, normals, o);
  ASSERT_TRUE(e.has_value());
  const double angle = std::acos(std::clamp(e->towardsLight.dot(l), -1.0f, 1.0f)) * 180.0 / M_PI;
  EXPECT_LT(angle, 1.0);  // degrees
  EXPECT_NEAR(e->a, a, 0.05 * a);
  EXPECT_NEAR(e->b, b, 0.05 * b);
}

TEST(LightEstimation, TooFewSamplesGiveNoEstimate) {
  const cv::Mat color = cv::Mat::zeros(20, 20, CV_8UC3), depth = cv::Mat::zeros(20, 20, CV_32FC1),
                normals = cv::Mat::zeros(20, 20, CV_32FC3);
  EXPECT_FALSE(estimateMainLight(color, depth, normals).has_value());
}

}  // namespace
}  // namespace geomr
