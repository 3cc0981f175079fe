#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/error.hpp"

namespace geomr {
namespace {

CameraIntrinsics nyuColour() {
  // NYU Depth v2 colour calibration: strong radial distortion, a real case.
  CameraIntrinsics k =
      CameraIntrinsics::fromFocal(640, 480, 518.8579, 519.4696, 325.5824, 253.7362);
  k.distortion = {0.20797, -0.58614, 0.00072231, 0.00104796, 0.49857};
  return k;
}

TEST(CameraIntrinsics, ProjectBackprojectRoundTripWithoutDistortion) {
  const auto k = CameraIntrinsics::fromFocal(640, 480, 585, 585, 320, 240);
  const Eigen::Vector3d p(0.3, -0.2, 1.7);
  const Eigen::Vector2d uv = k.project(p);
  EXPECT_NEAR(uv.x(), 585 * 0.3 / 1.7 + 320, 1e-9);
  EXPECT_NEAR(uv.y(), 585 * -0.2 / 1.7 + 240, 1e-9);
  EXPECT_LT((k.backproject(uv.x(), uv.y(), 1.7) - p).norm(), 1e-9);  // metres
}

TEST(CameraIntrinsics, DistortedProjectionMatchesOpenCV) {
  const auto k = nyuColour();
  std::vector<cv::Point3d> points;
  for (double x = -0.5; x <= 0.5; x += 0.25) {
    for (double y = -0.4; y <= 0.4; y += 0.2) points.emplace_back(x, y, 1.3);
  }
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(k.matrix()),
                    std::vector<double>(k.distortion.begin(), k.distortion.end()), expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d uv = k.project({points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(uv.x(), expected[i].x, 1e-6) << i;  // pixels
    EXPECT_NEAR(uv.y(), expected[i].y, 1e-6) << i;
  }
}

TEST(CameraIntrinsics, DistortedBackprojectionInvertsProjection) {
  const auto k = nyuColour();
  for (int v = 40; v < 480; v += 100) {
    for (int u = 40; u < 640; u += 100) {
      const Eigen::Vector3d p = k.backproject(u, v, 2.0);
      EXPECT_NEAR(p.z(), 2.0, 1e-12);
      const Eigen::Vector2d uv = k.project(p);
      EXPECT_NEAR(uv.x(), u, 1e-3) << u << "," << v;  // pixels
      EXPECT_NEAR(uv.y(), v, 1e-3) << u << "," << v;
    }
  }
}

TEST(CameraIntrinsics, FieldOfViewGivesFocalLength) {
  // OpenNI2 Kinect v1 depth: 1.0145 rad horizontal field of view over 640 pixels.
  const auto k = CameraIntrinsics::fromHorizontalFov(640, 480, 1.0145);
  EXPECT_NEAR(k.fx, 320.0 / std::tan(1.0145 / 2), 1e-9);
  EXPECT_NEAR(k.fx, 576.0, 2.0);
  EXPECT_DOUBLE_EQ(k.fx, k.fy);
  EXPECT_DOUBLE_EQ(k.cx, 319.5);
}

TEST(CameraIntrinsics, CropAndScaleKeepRaysFixed) {
  const auto k = CameraIntrinsics::fromFocal(640, 480, 585, 585, 320, 240);
  const Eigen::Vector3d p(0.1, 0.05, 1.0);
  const auto c = k.cropped(cv::Rect(40, 30, 560, 420));
  EXPECT_EQ(c.width, 560);
  EXPECT_NEAR((c.project(p) - (k.project(p) - Eigen::Vector2d(40, 30))).norm(), 0.0, 1e-9);
  const auto s = k.scaled(0.5);
  EXPECT_EQ(s.width, 320);
  // Pixel centre convention: u' + 0.5 = (u + 0.5) / 2.
  EXPECT_NEAR(s.project(p).x() + 0.5, (k.project(p).x() + 0.5) * 0.5, 1e-9);
  EXPECT_THROW(k.cropped(cv::Rect(600, 0, 100, 10)), PreconditionError);
}

TEST(CameraIntrinsics, ValidateRejectsNaNAndZeroFocal) {
  auto k = CameraIntrinsics::fromFocal(640, 480, 585, 585, 320, 240);
  EXPECT_NO_THROW(k.validate("test"));
  k.fx = 0.0;
  EXPECT_THROW(k.validate("test"), InputError);
  k.fx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(k.validate("test"), InputError);
  k.fx = 585;
  k.width = 0;
  EXPECT_THROW(k.validate("test"), InputError);
}

// Issue 20 A.5: fx = 1e-300 and cx = 1e300 were accepted and overflowed the TSDF's coordinates.
TEST(CameraIntrinsics, ValidateRejectsValuesOutsideTheDocumentedRanges) {
  auto rejected = [](const CameraIntrinsics& k, const std::string& needle) {
    try {
      k.validate("intrinsics file 'k.txt'");
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("intrinsics file 'k.txt'"), std::string::npos) << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << msg;
      return;
    }
    ADD_FAILURE() << "accepted " << k.width << " x " << k.height << ", fx " << k.fx << ", fy "
                  << k.fy << ", cx " << k.cx << ", cy " << k.cy;
  };
  const auto good = CameraIntrinsics::fromFocal(640, 480, 585, 585, 320, 240);
  auto k = good;
  k.fx = 1e-300;
  rejected(k, "focal length");
  k = good;
  k.fy = 2e6;
  rejected(k, "focal length");
  k = good;
  k.cx = 1e300;
  rejected(k, "principal point");
  k = good;
  k.cy = -1.5e5;
  rejected(k, "principal point");
  k = good;
  k.width = 16385;
  rejected(k, "image size");
  k = good;
  k.height = 100000;
  rejected(k, "image size");

  // Legitimate extremes stay accepted: a 170 degree field of view over 8 pixels (fx = 0.35 px,
  // what `env-eval --fov 170 --width 8` builds), a 1 degree one over 16384 pixels
  // (fx = 9.4e5 px), and a crop whose principal point lies outside the cropped image.
  EXPECT_NO_THROW(CameraIntrinsics::fromHorizontalFov(8, 8, 170.0 * M_PI / 180.0).validate("a"));
  EXPECT_NO_THROW(
      CameraIntrinsics::fromHorizontalFov(16384, 16384, 1.0 * M_PI / 180.0).validate("b"));
  EXPECT_NO_THROW(good.cropped(cv::Rect(400, 300, 200, 150)).validate("c"));
}

}  // namespace
}  // namespace geomr
