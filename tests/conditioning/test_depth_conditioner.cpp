// The four conditioning stages in order, on real frames.

#include <gtest/gtest.h>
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
