// `geomr demo` without speckles at its occlusion edges (issue 17 section 6): isolated outlier
// pixels within 3 px of the virtual mask's edges that the camera image does not have itself,
// counted by a reference written here pixel by pixel (independent of the library's
// countEdgeOutliers), stay at most 10 per frame, and the demo's stats report the reference's
// counts for every frame.

#include <algorithm>
#include <array>
#include <cstdlib>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geomr/lighting/edge_outliers.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
using test::runCli;

struct Speckles {
  int outliers = 0;        ///< counted pixels
  int cameraOutliers = 0;  ///< outliers the camera image has too (not counted)
  int band = 0;            ///< pixels within the band
};

/// Whether a channel of `image` at (x, y) differs from that channel's 3 x 3 median (edges
/// replicated) by more than `levels`.
bool isOutlier(const cv::Mat& image, int x, int y, int levels) {
  const auto clampX = [&](int u) { return std::clamp(u, 0, image.cols - 1); };
  const auto clampY = [&](int v) { return std::clamp(v, 0, image.rows - 1); };
  bool outlier = false;
  for (int c = 0; c < 3; ++c) {
    std::array<int, 9> w{};
    for (int i = 0; i < 9; ++i) {
      w[i] = image.at<cv::Vec3b>(clampY(y + i / 3 - 1), clampX(x + i % 3 - 1))[c];
    }
    std::nth_element(w.begin(), w.begin() + 4, w.end());
    outlier |= std::abs(image.at<cv::Vec3b>(y, x)[c] - w[4]) > levels;
  }
  return outlier;
}

/// The measure by its definition: an outlier of `image` (isOutlier) counts when its
/// (2 r + 1)^2 window, clipped to the image, holds both mask and non-mask pixels, and, given
/// `camera`, when the camera image is no outlier there (else it is the camera's own texture).
Speckles referenceSpeckles(const cv::Mat& image, const cv::Mat& mask,
                           const cv::Mat& camera = cv::Mat(), int levels = 60, int r = 3) {
  Speckles s;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      bool in = false, out = false;
      for (int v = std::max(0, y - r); v <= std::min(image.rows - 1, y + r); ++v) {
        for (int u = std::max(0, x - r); u <= std::min(image.cols - 1, x + r); ++u) {
          (mask.at<std::uint8_t>(v, u) ? in : out) = true;
        }
      }
      if (!in || !out) continue;
      ++s.band;
      if (!isOutlier(image, x, y, levels)) continue;
      if (!camera.empty() && isOutlier(camera, x, y, levels)) {
        ++s.cameraOutliers;
      } else {
        ++s.outliers;
      }
    }
  }
  return s;
}

TEST(DemoEdges, ReferenceCountsIsolatedPixelsNearTheMaskEdgeOnly) {
  // A virtual left half (bright) over a dark camera image: the straight edge itself is no
  // outlier (a 3 x 3 median keeps straight edges); speckles more than 60 levels off within 3 px
  // of it count on either side, one exactly 60 off or 15 px away does not.
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(40, 50, 60));
  cv::Mat mask = cv::Mat::zeros(image.size(), CV_8UC1);
  mask.colRange(0, 32).setTo(255);
  image.colRange(0, 32).setTo(cv::Scalar(200, 190, 180));
  EXPECT_EQ(referenceSpeckles(image, mask).outliers, 0);
  EXPECT_EQ(referenceSpeckles(image, mask).band, 48 * 6);  // columns 29..34
  image.at<cv::Vec3b>(20, 34) = {40, 50, 121};             // 61 levels off in one channel: counted
  image.at<cv::Vec3b>(10, 30) = {0, 190, 180};             // on the virtual side: counted
  image.at<cv::Vec3b>(40, 33) = {40, 110, 60};             // exactly 60 off: not counted
  image.at<cv::Vec3b>(30, 47) = {255, 255, 255};           // far from the edge: not counted
  EXPECT_EQ(referenceSpeckles(image, mask).outliers, 2);
  // A camera image with the first speckle in its own texture: that one is the camera's.
  cv::Mat camera(image.size(), CV_8UC3, cv::Scalar(40, 50, 60));
  camera.at<cv::Vec3b>(20, 34) = {40, 50, 121};
  const Speckles withCamera = referenceSpeckles(image, mask, camera);
  EXPECT_EQ(withCamera.outliers, 1);
  EXPECT_EQ(withCamera.cameraOutliers, 1);
  // The library's measure agrees.
  const EdgeOutliers e = countEdgeOutliers(image, mask, {}, camera);
  EXPECT_EQ(e.count, 1u);
  EXPECT_EQ(e.cameraCount, 1u);
}

TEST(DemoEdges, AtMostTenSpecklesPerFrameAlongOcclusionEdges) {
  test::TempDir dir;
  const auto r = runCli({"demo", "--out", dir / "demo"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  // The camera frames the demo rendered over: its source, conditioned with the defaults as the
  // demo's scene does.
  const auto c = runCli({"condition", test::sevenScenesDir(), "--out", dir / "camera"});
  ASSERT_EQ(c.exitCode, 0) << c.err;
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(dir / "demo/render/stats.json"));
  const std::size_t frames = stats["frames"].get<std::size_t>();
  ASSERT_GE(frames, 4u);
  ASSERT_EQ(stats["per_frame"].size(), frames);
  char name[64];
  for (std::size_t i = 0; i < frames; ++i) {
    std::snprintf(name, sizeof name, "_%06zu.png", i);
    const cv::Mat image = cv::imread(dir / ("demo/render/frame" + std::string(name)));
    const cv::Mat mask = cv::imread(dir / ("demo/render/aov/virtual_mask" + std::string(name)),
                                    cv::IMREAD_UNCHANGED);
    ASSERT_EQ(image.type(), CV_8UC3) << i;
    ASSERT_EQ(mask.type(), CV_8UC1) << i;
    const cv::Mat camera = cv::imread(dir / ("camera/color" + std::string(name)));
    ASSERT_EQ(camera.size(), image.size()) << i;
    const Speckles s = referenceSpeckles(image, mask, camera);
    // The objects are in view: their edges make a band of thousands of pixels (measured: about
    // 3000 in every frame at 640 x 480).
    EXPECT_GT(s.band, 1000) << "frame " << i;
    // Issue 17's goal (before the fix: 21 to 47 per frame on these frames, mean 34).
    EXPECT_LE(s.outliers, 10) << "frame " << i;
    EXPECT_EQ(stats["per_frame"][i].value("edge_outliers", -1), s.outliers) << "frame " << i;
    EXPECT_EQ(stats["per_frame"][i].value("edge_outliers_camera", -1), s.cameraOutliers)
        << "frame " << i;
  }
}

}  // namespace
}  // namespace geomr
