// Edge self-calibration of the depth-to-colour mapping (docs/design.md section 3, "Edge
// self-calibration"): a synthetic sequence whose depth camera differs from its colour camera (the
// truth is known by construction) and the frames that do not constrain the mapping.

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/conditioning/edge_calibration.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/synthetic_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

void record(const std::string& key, double value) {
  std::ostringstream s;
  s << value;
  ::testing::Test::RecordProperty(key, s.str());
}

/// The misregistered Kinect: the depth camera 2.5 cm to the side of the colour camera,
/// with a focal length 10 % larger, Kinect v1 depth noise; the frames claim to be registered.
SyntheticSourceOptions misregisteredOptions() {
  SyntheticSourceOptions o;
  o.frames = 10;
  o.depthFocalScale = 1.1;
  o.depthToColor = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.025, 0.0, 0.0));
  return o;
}

class EdgeCalibrationSynthetic : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SyntheticSource source(misregisteredOptions());
    for (std::size_t i = 0; i < *source.info().frameCount; ++i) sFrames.push_back(source.read(i));
    sCalibration = calibrateDepthToColor(sFrames);
  }
  static void TearDownTestSuite() { sFrames.clear(); }

  static std::vector<RgbdFrame> sFrames;
  static EdgeCalibration sCalibration;
};

std::vector<RgbdFrame> EdgeCalibrationSynthetic::sFrames;
EdgeCalibration EdgeCalibrationSynthetic::sCalibration;

TEST_F(EdgeCalibrationSynthetic, FramesClaimToBeRegistered) {
  ASSERT_FALSE(sFrames.empty());
  EXPECT_EQ(sFrames[0].depthIntrinsics, sFrames[0].colorIntrinsics);
  EXPECT_TRUE(sFrames[0].depthToColor.matrix().isIdentity());
}

TEST_F(EdgeCalibrationSynthetic, RecoversTheTrueMappingFromRegistered) {
  const SyntheticSourceOptions o = misregisteredOptions();
  const double f = o.focal * o.depthFocalScale;
  const CameraIntrinsics trueDepth =
      CameraIntrinsics::fromFocal(o.width, o.height, f, f, o.width / 2.0, o.height / 2.0);
  const CameraIntrinsics& color = sFrames[0].colorIntrinsics;
  // Reprojection of every depth contour pixel into colour: estimated against true mapping.
  double sum = 0.0;
  std::size_t n = 0;
  for (const RgbdFrame& frame : sFrames) {
    std::vector<cv::Point> pixels;
    cv::findNonZero(occludingContours(frame.depth), pixels);
    for (const cv::Point& q : pixels) {
      const double z = frame.depth.at<float>(q);
      const Eigen::Vector2d truth =
          color.project(o.depthToColor * trueDepth.backproject(q.x, q.y, z));
      const Eigen::Vector2d estimate = color.project(
          sCalibration.depthToColor * sCalibration.depthIntrinsics.backproject(q.x, q.y, z));
      sum += (estimate - truth).squaredNorm();
      ++n;
    }
  }
  ASSERT_GT(n, 1000u);
  const double rmsPx = std::sqrt(sum / static_cast<double>(n));
  const double translationErrorM =
      (sCalibration.depthToColor.translation() - o.depthToColor.translation()).norm();
  record("reprojection_rms_px", rmsPx);
  record("translation_error_m", translationErrorM);
  record("focal_scale", sCalibration.stats.focalScale);
  record("alignment_before_px", sCalibration.alignmentBeforePx);
  record("alignment_after_px", sCalibration.alignmentAfterPx);
  EXPECT_LT(rmsPx, 0.5) << "pixels RMS against the true mapping";
  EXPECT_LT(translationErrorM, 0.005) << "metres";
  EXPECT_NEAR(sCalibration.stats.focalScale, 1.1, 0.01);
  EXPECT_EQ(sCalibration.colorIntrinsics, color);
  EXPECT_EQ(sCalibration.stats.frames, sFrames.size());
}

TEST_F(EdgeCalibrationSynthetic, AlignmentReachesThatOfTheTrueMapping) {
  const SyntheticSourceOptions o = misregisteredOptions();
  const double f = o.focal * o.depthFocalScale;
  const CameraIntrinsics trueDepth =
      CameraIntrinsics::fromFocal(o.width, o.height, f, f, o.width / 2.0, o.height / 2.0);
  double sum = 0.0;
  for (const RgbdFrame& frame : sFrames) {
    const cv::Mat mapped =
        mapDepthToColor(frame.depth, trueDepth, frame.colorIntrinsics, o.depthToColor).depth;
    sum += measureEdgeAlignment(mapped, frame.color).meanDistancePx;
  }
  const double truePx = sum / static_cast<double>(sFrames.size());
  record("alignment_true_mapping_px", truePx);
  // Contours without a colour edge keep even the true mapping's measure above 0 (about 6 px).
  EXPECT_LT(sCalibration.alignmentAfterPx, truePx + 0.3) << "pixels";
  EXPECT_LT(sCalibration.alignmentAfterPx, 0.7 * sCalibration.alignmentBeforePx);
}

// ---- Frames that do not constrain the mapping -------------------------------------------------

/// A registered 640 x 480 frame (focal 585) of depth `depth` and a grey colour image with a
/// vertical bright stripe, so that colour has edges.
RgbdFrame frameOf(const cv::Mat& depth, std::size_t index) {
  RgbdFrame frame;
  frame.index = index;
  frame.depth = depth;
  frame.color = cv::Mat(480, 640, CV_8UC3, cv::Scalar(60, 60, 60));
  frame.color(cv::Rect(200, 0, 100, 480)).setTo(cv::Scalar(200, 200, 200));
  frame.colorIntrinsics = CameraIntrinsics::fromFocal(640, 480, 585, 585, 319.5, 239.5);
  frame.depthIntrinsics = frame.colorIntrinsics;
  return frame;
}

TEST(EdgeCalibrationRefusal, FlatSceneIsRefused) {
  const cv::Mat plane(480, 640, CV_32FC1, cv::Scalar(2.0f));
  const std::string message = test::inputErrorOf([&] {
    calibrateDepthToColor({frameOf(plane, 0), frameOf(plane, 1), frameOf(plane, 2)});
  });
  EXPECT_NE(message.find("occluding-contour points"), std::string::npos) << message;
}

TEST(EdgeCalibrationRefusal, ContoursAtOneDepthAreRefused) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(200, 100, 200, 250)).setTo(1.0f);  // a box 1 m in front of a wall at 2 m
  const std::string message = test::inputErrorOf([&] {
    calibrateDepthToColor({frameOf(depth, 0), frameOf(depth, 1), frameOf(depth, 2)});
  });
  EXPECT_NE(message.find("one depth"), std::string::npos) << message;
}

TEST(EdgeCalibrationRefusal, TooFewFramesAreRefused) {
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(200, 100, 200, 250)).setTo(1.0f);
  const std::string message =
      test::inputErrorOf([&] { calibrateDepthToColor({frameOf(depth, 0)}); });
  EXPECT_NE(message.find("1 frames with depth and colour (expected at least 2)"), std::string::npos)
      << message;
}

TEST(EdgeCalibrationRefusal, FramesWithAnotherNominalMappingAreRefused) {
  const cv::Mat plane(480, 640, CV_32FC1, cv::Scalar(2.0f));
  RgbdFrame other = frameOf(plane, 1);
  other.depthIntrinsics.fx = 600;
  EdgeCalibrator calibrator;
  calibrator.addFrame(frameOf(plane, 0));
  EXPECT_THROW(calibrator.addFrame(other), InputError);
}

TEST(EdgeCalibrationOptions, InvalidOptionsArePreconditionErrors) {
  EdgeCalibrationOptions o;
  o.focalScaleStep = 0.0;
  EXPECT_THROW(o.validate(), PreconditionError);
  EXPECT_THROW(EdgeCalibrator{o}, PreconditionError);
  o = {};
  o.lossScalePx = -1.0;
  EXPECT_THROW(o.validate(), PreconditionError);
  EXPECT_NO_THROW(EdgeCalibrationOptions{}.validate());
}

}  // namespace
}  // namespace geomr
