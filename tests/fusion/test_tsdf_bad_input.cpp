// Regression tests of issue 20 section A.5: TSDF voxel and block coordinates overflowed int for
// far-away points (a pose translation of 1e30 m, fx = 1e-300, cx = 1e300 were accepted and 338
// empty blocks appeared at wrapped coordinates). The volume keeps its index range on its own:
// bands outside it are skipped (the frame is an input error when nothing is left), rays are
// clipped to it, and point queries outside it find nothing.

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/fusion/tsdf_volume.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
using test::inputErrorOf;

CameraIntrinsics kinect() { return CameraIntrinsics::fromFocal(640, 480, 525, 525, 319.5, 239.5); }

/// The volume's range on each axis: 1048544 voxels (2^20 less 4 blocks of 8, tsdf_volume.cpp).
double rangeMetres(const TsdfVolume& v) { return 1048544 * v.options().voxelSize; }

/// Identity rotation: the camera looks along world +z from `position` (metres).
RigidTransform cameraAt(const Eigen::Vector3d& position) {
  return RigidTransform(Eigen::Matrix3d::Identity(), position);
}

TEST(TsdfCoordinateRange, PoseFarBeyondTheRangeIsAnInputErrorAndAllocatesNothing) {
  // Built in memory, bypassing the pose file check (1e5 m): 1e30 m is 1e32 voxels, far beyond
  // int; before the fix its blocks were allocated at wrapped coordinates.
  TsdfVolume volume;
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(1.5f));
  for (const double t : {1e30, -1e30, 1e38, 2.0 * rangeMetres(volume)}) {
    const std::string msg = inputErrorOf([&] {
      volume.integrate(depth, kinect(), cameraAt({t, 0, 0}));
    });
    EXPECT_NE(msg.find("TSDF integrate"), std::string::npos) << msg;
    EXPECT_NE(msg.find("range"), std::string::npos) << msg;
    EXPECT_EQ(volume.memoryStats().blocks, 0u) << t;
    EXPECT_EQ(volume.framesIntegrated(), 0u) << t;
  }
}

TEST(TsdfCoordinateRange, ExtremeIntrinsicsAreRejectedOrTheirFarPointsSkipped) {
  TsdfVolume volume;
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(1.5f));
  const RigidTransform pose = cameraAt({0, 0, 0});
  // The values of the issue fail the intrinsics check.
  CameraIntrinsics k = kinect();
  k.fx = 1e-300;
  EXPECT_NE(inputErrorOf([&] { volume.integrate(depth, k, pose); }).find("intrinsics"),
            std::string::npos);
  k = kinect();
  k.cx = 1e300;
  EXPECT_NE(inputErrorOf([&] { volume.integrate(depth, k, pose); }).find("intrinsics"),
            std::string::npos);
  // The most extreme intrinsics the check accepts (fx = 0.1 px, cx = -1e5 px) put every pixel's
  // ray at x / z = (u + 1e5) / 0.1 >= 1e6, so at 1.5 m depth x >= 1.5e6 m, beyond the 10.5 km
  // range of 1 cm voxels: nothing to fuse, an input error, no block.
  k = CameraIntrinsics::fromFocal(640, 480, 0.1, 0.1, -1e5, 239.5);
  EXPECT_NE(inputErrorOf([&] { volume.integrate(depth, k, pose); }).find("range"),
            std::string::npos);
  EXPECT_EQ(volume.memoryStats().blocks, 0u);
  EXPECT_EQ(volume.framesIntegrated(), 0u);
}

TEST(TsdfCoordinateRange, PointsBeyondTheRangeAreSkippedAndTheRestFused) {
  // fx = fy = 0.1 px: pixel (319, 239) looks along (-5, -5, 1) and sees a point at depth 1.5 m,
  // (-7.5, -7.5, 1.5) m, inside the range; pixels (639, 239) and (0, 0) at depth 3.9 m see
  // x = +-3195 * 3.9 = 12460 m, beyond the 10485 m range of 1 cm voxels.
  TsdfVolume volume;
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 0.1, 0.1, 319.5, 239.5);
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0.0f));
  depth.at<float>(239, 319) = 1.5f;
  depth.at<float>(239, 639) = 3.9f;
  depth.at<float>(0, 0) = 3.9f;
  const IntegrationStats stats = volume.integrate(depth, k, cameraAt({0, 0, 0}));
  EXPECT_EQ(stats.validPixels, 3u);
  // The inside pixel's band is 2 * 0.04 m long along the ray, under one 8 cm block per axis:
  // at most one block boundary per axis, so 1 to 4 blocks; the far pixels add none.
  EXPECT_GE(stats.blocks, 1u);
  EXPECT_LE(stats.blocks, 4u);
  EXPECT_EQ(volume.memoryStats().blocks, stats.blocks);
  const auto near = volume.voxel(Eigen::Vector3d(-7.5, -7.5, 1.5));
  ASSERT_TRUE(near.has_value());
  EXPECT_LE(std::abs(near->first), volume.options().truncation);  // metres
  EXPECT_FALSE(volume.voxel(Eigen::Vector3d(12460.0, 0.0, 3.9)).has_value());
}

TEST(TsdfCoordinateRange, QueriesAndRayCastsOutsideTheRangeFindNothing) {
  TsdfVolume volume;
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(1.5f));
  volume.integrate(depth, kinect(), cameraAt({0, 0, 0}));
  ASSERT_GT(volume.memoryStats().blocks, 0u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(1e30, 0, 0), Eigen::Vector3d(0, -1e300, 1.5), Eigen::Vector3d(nan, 0, 1.5),
        Eigen::Vector3d(0, 0, 2.0 * rangeMetres(volume))}) {
    EXPECT_FALSE(volume.voxel(p).has_value()) << p.transpose();
    EXPECT_FALSE(volume.sampleDistance(p).has_value()) << p.transpose();
  }
  // A camera 1e30 m away sees nothing (its rays never enter the range).
  const CameraIntrinsics small = CameraIntrinsics::fromFocal(4, 4, 4, 4, 1.5, 1.5);
  const RayCastResult far = volume.rayCast(small, cameraAt({1e30, 0, -1e30}));
  EXPECT_EQ(cv::countNonZero(far.depth), 0);
  // A ray with a depth limit of 1e9 m stops where it leaves the range (10.5 km, about 1.3e5
  // absent blocks) instead of stepping 1e9 m; looking away from the fused wall it hits nothing.
  RayCastOptions longRays;
  longRays.maxDepth = 1e9;
  const Eigen::Matrix3d halfTurnAboutY = Eigen::Vector3d(-1, 1, -1).asDiagonal();
  const RayCastResult away =
      volume.rayCast(small, RigidTransform(halfTurnAboutY, Eigen::Vector3d(0, 0, 1)), longRays);
  EXPECT_EQ(cv::countNonZero(away.depth), 0);
  // The same long rays towards the wall still find it at 1.5 m (to within a voxel).
  const RayCastResult towards = volume.rayCast(small, cameraAt({0, 0, 0}), longRays);
  EXPECT_NEAR(towards.depth.at<float>(1, 1), 1.5, 0.01);  // metres
}

TEST(TsdfCoordinateRange, VoxelSizeHasADocumentedRange) {
  auto rejected = [](double voxel) {
    TsdfVolumeOptions o;
    o.voxelSize = voxel;
    o.truncation = 4.0 * voxel;
    try {
      o.validate();
    } catch (const PreconditionError& e) {
      EXPECT_NE(std::string(e.what()).find("voxel size"), std::string::npos) << e.what();
      return true;
    }
    return false;
  };
  // 1e-6 m made OpenVDB throw ArithmeticError (a singular transform); 0.1 mm to 10 m is accepted.
  EXPECT_TRUE(rejected(1e-6));
  EXPECT_TRUE(rejected(9e-5));
  EXPECT_FALSE(rejected(1e-4));
  EXPECT_FALSE(rejected(10.0));
  EXPECT_TRUE(rejected(11.0));
  EXPECT_TRUE(rejected(1e300));
}

}  // namespace
}  // namespace geomr
