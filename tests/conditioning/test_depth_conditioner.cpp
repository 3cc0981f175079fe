// The four conditioning stages in order, on real frames.

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

TEST(DepthConditioner, RegisteredSevenScenesFrame) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  DepthConditioner conditioner;
  const ConditionedFrame out = conditioner.process(frame);
  // Registered and fully inside the field of view: no crop, same intrinsics.
  EXPECT_EQ(out.crop, cv::Rect(0, 0, 640, 480));
  EXPECT_EQ(out.intrinsics, frame.colorIntrinsics);
  ASSERT_EQ(out.depth.type(), CV_32FC1);
  ASSERT_EQ(out.depth.size(), cv::Size(640, 480));
  // Filling adds valid pixels, never removes any.
  const int before = cv::countNonZero(frame.depth > 0.0f);
  const int after = cv::countNonZero(out.depth > 0.0f);
  EXPECT_GT(after, before);
  const cv::Mat validity = out.validity();
  EXPECT_EQ(cv::countNonZero(validity == 255), before);
  EXPECT_EQ(cv::countNonZero(validity == 128), after - before);
  EXPECT_EQ(cv::countNonZero(validity == 0), 640 * 480 - after);
  // Smoothing moves measured depth by at most a few centimetres (Kinect noise + edges).
  cv::Mat diff;
  cv::absdiff(out.depth, frame.depth, diff);
  const double meanShift = cv::mean(diff, validity == 255)[0];
  EXPECT_LT(meanShift, 0.01) << "metres";
  EXPECT_GT(meanShift, 0.0);
  const auto& t = out.timings;
  EXPECT_GE(t.totalMs, t.mapMs + t.cropMs + t.fillMs + t.filterMs - 1e-6);
}

TEST(DepthConditioner, NyuFrameIsMappedAndCropped) {
  const RgbdFrame frame = openSource(test::dataPath("rgbd/single/nyu"))->read(0);
  DepthConditioner conditioner;
  const ConditionedFrame out = conditioner.process(frame);
  // The depth camera sees less than the colour camera: the crop is strictly inside.
  EXPECT_LT(out.crop.area(), 640 * 480);
  EXPECT_GT(out.crop.area(), 640 * 480 / 2);
  EXPECT_EQ(out.depth.size(), out.crop.size());
  EXPECT_EQ(out.color.size(), out.crop.size());
  EXPECT_DOUBLE_EQ(out.intrinsics.cx, frame.colorIntrinsics.cx - out.crop.x);
  EXPECT_DOUBLE_EQ(out.intrinsics.fx, frame.colorIntrinsics.fx);
  EXPECT_GT(cv::countNonZero(out.depth > 0.0f), out.crop.area() * 8 / 10);
  ASSERT_TRUE(conditioner.crop());
  EXPECT_EQ(*conditioner.crop(), out.crop);  // kept for the next frames
  // The single frame's pose is the depth camera's (identity); the conditioned frame, in the colour
  // grid, carries the colour camera's: depthToColor^-1.
  ASSERT_TRUE(out.cameraToWorld);
  EXPECT_TRUE(out.cameraToWorld->matrix().isApprox(frame.depthToColor.inverse().matrix(), 1e-12));
  EXPECT_GT(out.cameraToWorld->translation().norm(), 0.01);  // metres: NYU's real baseline
}

// A colour camera with NYU-like lens distortion looking at the plane z - 0.3 x = 2 m (depth camera
// frame) with bright dots on it. Conditioning replaces the colour camera by its pinhole camera:
// the dots must sit at their pinhole projections and the depth must be the plane's along the
// pinhole rays. OpenCV's projectPoints draws the distorted image (the reference lens model).
TEST(DepthConditioner, DistortedColourCameraBecomesItsPinholeCamera) {
  CameraIntrinsics pinhole;
  pinhole.width = 640;
  pinhole.height = 480;
  pinhole.fx = pinhole.fy = 525.0;
  pinhole.cx = 319.5;
  pinhole.cy = 239.5;
  RgbdFrame frame;
  frame.depthIntrinsics = pinhole;
  frame.colorIntrinsics = pinhole;
  frame.colorIntrinsics.distortion = {0.2, -0.4, 0.001, -0.001, 0.0};
  const Eigen::Vector3d baseline(0.025, 0.0, 0.0);  // metres, depth to colour
  frame.depthToColor = RigidTransform(Eigen::Matrix3d::Identity(), baseline);
  const auto planeDepth = [](double rayX, double offset) { return offset / (1.0 - 0.3 * rayX); };
  frame.depth = cv::Mat(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      frame.depth.at<float>(v, u) =
          static_cast<float>(planeDepth((u - pinhole.cx) / pinhole.fx, 2.0));
    }
  }
  // Dots: points of the plane in the colour frame, on a grid of pinhole pixels.
  const double colourOffset = 2.0 - 0.3 * baseline.x();  // z - 0.3 x in the colour frame
  std::vector<cv::Point3d> points;
  std::vector<cv::Point2d> pinholePixels;
  for (int gv = 60; gv <= 420; gv += 90) {
    for (int gu = 60; gu <= 580; gu += 130) {
      const double rx = (gu - pinhole.cx) / pinhole.fx, ry = (gv - pinhole.cy) / pinhole.fy;
      const double z = planeDepth(rx, colourOffset);
      points.emplace_back(rx * z, ry * z, z);
      pinholePixels.emplace_back(gu, gv);
    }
  }
  std::vector<cv::Point2d> distortedPixels;
  const cv::Matx33d k(pinhole.fx, 0, pinhole.cx, 0, pinhole.fy, pinhole.cy, 0, 0, 1);
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k,
                    frame.colorIntrinsics.distortion, distortedPixels);
  cv::Mat grey(480, 640, CV_32FC1, cv::Scalar(0));
  for (const cv::Point2d& d : distortedPixels) {
    for (int v = std::max(0, int(d.y) - 6); v <= std::min(479, int(d.y) + 6); ++v) {
      for (int u = std::max(0, int(d.x) - 6); u <= std::min(639, int(d.x) + 6); ++u) {
        const double r2 = (u - d.x) * (u - d.x) + (v - d.y) * (v - d.y);
        grey.at<float>(v, u) += static_cast<float>(250.0 * std::exp(-r2 / (2.0 * 1.5 * 1.5)));
      }
    }
  }
  grey.convertTo(grey, CV_8UC1);
  cv::cvtColor(grey, frame.color, cv::COLOR_GRAY2RGB);

  DepthConditionerOptions o;
  o.crop = false;
  o.fillHoles = false;
  o.smooth = false;
  const ConditionedFrame out = DepthConditioner(o).process(frame);
  EXPECT_FALSE(out.intrinsics.hasDistortion());
  EXPECT_EQ(out.intrinsics, pinhole);

  double largestLensShift = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    largestLensShift = std::max(largestLensShift, cv::norm(distortedPixels[i] - pinholePixels[i]));
    const cv::Rect window(int(pinholePixels[i].x) - 5, int(pinholePixels[i].y) - 5, 11, 11);
    cv::Mat patch;
    cv::extractChannel(out.color(window), patch, 0);
    const cv::Moments m = cv::moments(patch);
    ASSERT_GT(m.m00, 0.0) << "no dot near pinhole pixel " << pinholePixels[i];
    const cv::Point2d centroid(window.x + m.m10 / m.m00, window.y + m.m01 / m.m00);
    EXPECT_LT(cv::norm(centroid - pinholePixels[i]), 0.25) << "pixels, dot " << i;
  }
  EXPECT_GT(largestLensShift, 5.0) << "pixels: the lens must matter for this test to mean anything";

  double sumError = 0.0;
  int valid = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const float z = out.depth.at<float>(v, u);
      if (z <= 0.0f) continue;
      sumError += std::abs(z - planeDepth((u - pinhole.cx) / pinhole.fx, colourOffset));
      ++valid;
    }
  }
  ASSERT_GT(valid, 640 * 480 * 9 / 10);
  EXPECT_LT(sumError / valid, 1e-3) << "metres, mean depth error along the pinhole rays";
}

TEST(DepthConditioner, ExplicitCropAndStagesOff) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(1);
  DepthConditionerOptions o;
  o.cropRect = cv::Rect(40, 30, 560, 420);
  o.fillHoles = false;
  o.smooth = false;
  const ConditionedFrame out = DepthConditioner(o).process(frame);
  EXPECT_EQ(out.crop, *o.cropRect);
  EXPECT_DOUBLE_EQ(out.intrinsics.cx, 320.0 - 40.0);
  // With filling and smoothing off the depth is the input's, cropped.
  EXPECT_EQ(cv::norm(out.depth, frame.depth(*o.cropRect), cv::NORM_INF), 0.0);
}

TEST(DepthConditioner, BadFrames) {
  RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  DepthConditioner conditioner;
  RgbdFrame noDepth = frame;
  noDepth.depth = cv::Mat();
  EXPECT_THROW(conditioner.process(noDepth), InputError);
  RgbdFrame mismatched = frame;
  cv::resize(frame.depth, mismatched.depth, cv::Size(320, 240), 0, 0, cv::INTER_NEAREST);
  EXPECT_THROW(conditioner.process(mismatched), PreconditionError);  // depth off its intrinsics
  RgbdFrame grey = frame;
  grey.color = cv::Mat(frame.color.size(), CV_8UC1, cv::Scalar(128));
  EXPECT_THROW(conditioner.process(grey), PreconditionError);  // colour not CV_8UC3
  RgbdFrame badFocal = frame;
  badFocal.colorIntrinsics.fx = std::nan("");
  EXPECT_THROW(conditioner.process(badFocal), InputError);
  RgbdFrame allInvalid = frame;
  allInvalid.depth = cv::Mat::zeros(frame.depth.size(), CV_32FC1);
  const ConditionedFrame out = DepthConditioner().process(allInvalid);
  EXPECT_EQ(cv::countNonZero(out.depth), 0);
  DepthConditionerOptions bad;
  bad.cropCoverage = 0.0;
  EXPECT_THROW(DepthConditioner{bad}, PreconditionError);
}

}  // namespace
}  // namespace geomr
