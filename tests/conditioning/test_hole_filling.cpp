// Hole filling: error against depth removed from real frames, and no fill across discontinuities.

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/hole_filling.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

cv::Mat labelsOf(const cv::Mat& depth) {
  cv::Mat label(depth.size(), CV_8UC1, cv::Scalar(kDepthHole));
  label.setTo(kDepthMeasured, depth > 0.0f);
  return label;
}

struct Punched {
  cv::Mat depth, truth, label;
  int pixels = 0;
};

/// Punches `count` square holes of `side` pixels into fully measured parts of `depth`.
Punched punchHoles(const cv::Mat& depth, int count, int side, unsigned seed) {
  Punched p{depth.clone(), depth.clone(), labelsOf(depth), 0};
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> ux(8, depth.cols - side - 8), uy(8, depth.rows - side - 8);
  for (int placed = 0, tries = 0; placed < count && tries < 100 * count; ++tries) {
    const cv::Rect r(ux(rng), uy(rng), side, side);
    // Whole square and a 2-pixel ring measured, so the truth is known and the hole is isolated.
    const cv::Rect ring(r.x - 2, r.y - 2, side + 4, side + 4);
    if (cv::countNonZero(p.depth(ring) > 0.0f) != ring.area()) continue;
    p.depth(r).setTo(0.0f);
    p.label(r).setTo(kDepthHole);
    p.pixels += r.area();
    ++placed;
  }
  return p;
}

TEST(HoleFilling, FilledDepthMatchesRemovedRealDepth) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  Punched p = punchHoles(frame.depth, 60, 8, 7);
  ASSERT_GT(p.pixels, 50 * 64);
  const cv::Mat originalHoles = p.label == kDepthHole;
  const int filled = fillDepthHoles(p.depth, p.label, frame.color);
  EXPECT_GE(filled, p.pixels);  // punched holes are small: every one is filled
  double sum = 0.0, maxErr = 0.0;
  std::vector<double> errors;
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      if (p.truth.at<float>(v, u) <= 0.0f || frame.depth.at<float>(v, u) <= 0.0f) continue;
      if (p.label.at<uchar>(v, u) != kDepthFilled) continue;
      const double e = std::abs(p.depth.at<float>(v, u) - p.truth.at<float>(v, u)) * 1000.0;
      errors.push_back(e);
      sum += e;
      maxErr = std::max(maxErr, e);
    }
  }
  ASSERT_FALSE(errors.empty());
  std::sort(errors.begin(), errors.end());
  const double mean = sum / errors.size();
  const double p95 = errors[errors.size() * 95 / 100];
  RecordProperty("filled_pixels", static_cast<int>(errors.size()));
  RecordProperty("mean_error_mm", std::to_string(mean));
  RecordProperty("p95_error_mm", std::to_string(p95));
  // Kinect v1 depth at 1-3 m is quantised in steps of several mm; 8 px holes on real surfaces.
  EXPECT_LT(mean, 15.0) << "mean abs error of filled pixels, mm";
  EXPECT_LT(p95, 50.0) << "95th percentile, mm";
}

TEST(HoleFilling, NeverMixesDepthAcrossADiscontinuity) {
  // Two fronto-parallel planes, 1.0 m (left, red) and 2.0 m (right, blue), a hole across the edge.
  cv::Mat depth(120, 160, CV_32FC1, cv::Scalar(1.0f));
  depth(cv::Rect(80, 0, 80, 120)).setTo(2.0f);
  cv::Mat color(depth.size(), CV_8UC3, cv::Scalar(200, 30, 30));
  color(cv::Rect(80, 0, 80, 120)).setTo(cv::Scalar(30, 30, 200));
  const cv::Mat truth = depth.clone();
  cv::Mat label = labelsOf(depth);
  const cv::Rect hole(70, 50, 20, 20);
  depth(hole).setTo(0.0f);
  label(hole).setTo(kDepthHole);
  ASSERT_EQ(fillDepthHoles(depth, label, color), hole.area());
  for (int v = hole.y; v < hole.br().y; ++v) {
    for (int u = hole.x; u < hole.br().x; ++u) {
      EXPECT_NEAR(depth.at<float>(v, u), truth.at<float>(v, u), 1e-4) << u << "," << v;
    }
  }
}

TEST(HoleFilling, TiltedPlaneIsFilledExactly) {
  // A plane n.X = d seen by a 585 px camera: inverse depth is affine in the pixel coordinates,
  // so the fit reproduces it; a weighted mean would be biased by the plane's curvature in depth.
  const double fx = 585, cx = 80, cy = 60;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.5, -1.0).normalized();
  const double d = -1.5;  // metres
  cv::Mat depth(120, 160, CV_32FC1);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const Eigen::Vector3d ray((u - cx) / fx, (v - cy) / fx, 1.0);
      depth.at<float>(v, u) = static_cast<float>(d / n.dot(ray));
    }
  }
  const cv::Mat truth = depth.clone();
  cv::Mat label = labelsOf(depth);
  const cv::Rect hole(60, 40, 14, 12);
  depth(hole).setTo(0.0f);
  label(hole).setTo(kDepthHole);
  ASSERT_EQ(fillDepthHoles(depth, label, cv::Mat()), hole.area());
  for (int v = hole.y; v < hole.br().y; ++v) {
    for (int u = hole.x; u < hole.br().x; ++u) {
      EXPECT_NEAR(depth.at<float>(v, u), truth.at<float>(v, u), 1e-4) << u << "," << v;  // metres
    }
  }
}

TEST(HoleFilling, RealDiscontinuitiesAreNotBridged) {
  // Holes across real depth edges: every filled value must lie within the jump threshold of a
  // depth measured in its window (one layer's mean), never in the empty gap between two layers.
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  Punched p = punchHoles(frame.depth, 400, 10, 11);
  const cv::Mat before = p.depth.clone();
  HoleFillingOptions options;
  fillDepthHoles(p.depth, p.label, frame.color, options);
  int checked = 0, bridging = 0;
  const int r = options.radius + 12;  // window of the fill plus the hole itself
  for (int v = r; v < p.depth.rows - r; ++v) {
    for (int u = r; u < p.depth.cols - r; ++u) {
      if (p.label.at<uchar>(v, u) != kDepthFilled) continue;
      const float z = p.depth.at<float>(v, u);
      float nearest = 1e9f;
      for (int y = v - r; y <= v + r; ++y) {
        for (int x = u - r; x <= u + r; ++x) {
          const float m = before.at<float>(y, x);
          if (m > 0.0f) nearest = std::min(nearest, std::abs(m - z));
        }
      }
      ++checked;
      bridging += nearest > options.jumpBase + options.jumpPerMetre * z;
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_EQ(bridging, 0);
}

TEST(HoleFilling, LargeHolesAndOutsidePixelsStayInvalid) {
  cv::Mat depth(100, 100, CV_32FC1, cv::Scalar(1.5f));
  cv::Mat label = labelsOf(depth);
  depth(cv::Rect(10, 10, 30, 30)).setTo(0.0f);  // 900 px > maxHoleArea 600
  label(cv::Rect(10, 10, 30, 30)).setTo(kDepthHole);
  depth(cv::Rect(60, 60, 4, 4)).setTo(0.0f);  // small but outside the field of view
  label(cv::Rect(60, 60, 4, 4)).setTo(kDepthOutside);
  depth(cv::Rect(80, 20, 3, 3)).setTo(0.0f);  // small hole: filled
  label(cv::Rect(80, 20, 3, 3)).setTo(kDepthHole);
  EXPECT_EQ(fillDepthHoles(depth, label, cv::Mat()), 9);
  EXPECT_EQ(cv::countNonZero(depth(cv::Rect(10, 10, 30, 30))), 0);
  EXPECT_EQ(cv::countNonZero(depth(cv::Rect(60, 60, 4, 4))), 0);
  EXPECT_NEAR(depth.at<float>(21, 81), 1.5f, 1e-6);
  EXPECT_EQ(label.at<uchar>(21, 81), kDepthFilled);
}

TEST(HoleFilling, BadInput) {
  cv::Mat depth(10, 10, CV_32FC1, cv::Scalar(1.0f)), label = labelsOf(depth);
  cv::Mat wrongColor(5, 5, CV_8UC3);
  EXPECT_THROW(fillDepthHoles(depth, label, wrongColor), PreconditionError);
  cv::Mat intDepth(10, 10, CV_16UC1);
  EXPECT_THROW(fillDepthHoles(intDepth, label, cv::Mat()), PreconditionError);
  HoleFillingOptions bad;
  bad.radius = 0;
  EXPECT_THROW(fillDepthHoles(depth, label, cv::Mat(), bad), PreconditionError);
  // All invalid: nothing to take depth from, nothing filled, no crash.
  cv::Mat empty(10, 10, CV_32FC1, cv::Scalar(0.0f)), emptyLabel = labelsOf(empty);
  EXPECT_EQ(fillDepthHoles(empty, emptyLabel, cv::Mat()), 0);
}

}  // namespace
}  // namespace geomr
