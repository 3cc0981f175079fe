// Camera tracking on the TSDF: exact poses of a noise-free synthetic sequence, a known rigid motion
// of a real 7-Scenes frame (GeoMR's ICP and OpenCV's odometries), lost-frame detection and
// recovery, and clear errors for unusable frames. Expected poses come from the synthetic camera
// path or from the motion the test applies, never from the tracker.

#include <cmath>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/fusion/camera_tracker.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
using ::testing::HasSubstr;

constexpr double kRadToDeg = 180.0 / M_PI;

double millimetres(const RigidTransform& a, const RigidTransform& b) {
  return RigidTransform::translationDistance(a, b) * 1000.0;
}
double degrees(const RigidTransform& a, const RigidTransform& b) {
  return RigidTransform::angularDistance(a, b) * kRadToDeg;
}

/// Frame `index` of `source` without its pose: the tracker must not need it.
RgbdFrame withoutPose(FrameSource& source, std::size_t index) {
  RgbdFrame f = source.read(index);
  f.cameraToWorld.reset();
  return f;
}

TEST(CameraTracker, NoiseFreeSyntheticSequenceIsTrackedToSubMillimetre) {
  // The first 15 of 30 frames sweeping 40 degrees around the table (1.4 degrees and about 4 cm
  // per frame). 5 mm voxels: at 1 cm the fused surface itself is off by about 0.1 voxel (1 mm,
  // tests/fusion/test_tsdf.cpp), which the frame-to-model loop carries into the poses. Exact depth
  // needs no smoothing: the bilateral filter would round the corners it aligns by (0.3 mm more).
  auto source = openSource("synth://table?seed=1&frames=30&width=320&height=240&noise=none");
  CameraTrackerOptions options;
  options.volume.voxelSize = 0.005;
  options.volume.truncation = 0.02;
  options.depthFilter = TrackingDepthFilter::None;
  // A full-resolution model view and 4 full-resolution iterations: at half resolution its
  // 160 x 120 pixels (7.6 mm at 1 m) are coarser than the 5 mm voxels, and the nearest model
  // pixel's plane misses the exact depth by up to 1.4 mm RMS (the poses stay within the bounds
  // below); the residual is that of the last iteration, before its update.
  options.modelWidth = 320;
  options.iterations = {4, 5, 4};
  CameraTracker tracker(options);
  double worstMm = 0.0, worstDeg = 0.0;
  for (std::size_t i = 0; i < 15; ++i) {
    RgbdFrame frame = source->read(i);
    const RigidTransform truth = *frame.cameraToWorld;
    if (i > 0) frame.cameraToWorld.reset();  // the world frame is the first frame's pose
    const TrackingResult r = tracker.track(frame);
    ASSERT_FALSE(r.lost) << "frame " << i << ": " << r.lostReason;
    ASSERT_TRUE(r.integrated);
    worstMm = std::max(worstMm, millimetres(r.cameraToWorld, truth));
    worstDeg = std::max(worstDeg, degrees(r.cameraToWorld, truth));
    if (i > 0) {
      EXPECT_GT(r.inliers, r.validPixels / 2) << "frame " << i;
      EXPECT_LT(r.residualRms, 0.001) << "frame " << i;  // metres, exact depth
      EXPECT_GT(r.rayCastMs, 0.0);
    }
  }
  EXPECT_LT(worstMm, 1.0);
  EXPECT_LT(worstDeg, 0.1);
  EXPECT_EQ(tracker.volume().framesIntegrated(), 15u);
}

/// A known motion of the camera: 1.5 cm and 1 degree about a tilted axis, as between two frames
/// of a hand-held sensor at 30 Hz.
RigidTransform knownMotion() {
  return {Eigen::AngleAxisd(1.0 / kRadToDeg, Eigen::Vector3d(0.3, 1.0, 0.2).normalized())
              .toRotationMatrix(),
          {0.012, -0.005, 0.007}};
}

/// A real 7-Scenes frame at the identity, and the same surface seen from the moved camera:
/// the frame fused alone and ray cast at `motion` (depth and colour in the same camera).
std::pair<RgbdFrame, RgbdFrame> realFrameAndMovedView(const RigidTransform& motion) {
  auto source = openSource(test::sevenScenesDir());
  RgbdFrame a = source->read(0);
  a.cameraToWorld = RigidTransform::identity();
  TsdfVolume volume;
  volume.integrate(a.depth, a.depthIntrinsics, *a.cameraToWorld, a.color);
  const RayCastResult view = volume.rayCast(a.depthIntrinsics, motion);
  RgbdFrame b = a;
  b.index = 1;
  b.cameraToWorld.reset();
  b.depth = view.depth;
  b.color = view.color;
  return {a, b};
}

TEST(CameraTracker, KnownMotionOfARealFrameIsRecovered) {
  const RigidTransform motion = knownMotion();
  const auto [a, b] = realFrameAndMovedView(motion);
  ASSERT_GT(cv::countNonZero(b.depth > 0.0f), 200000);
  // Each method from the same two frames; OpenCV's odometries align the raw depth frame to
  // frame, GeoMR aligns to the volume, which the moved view was cast from.
  struct Expectation {
    TrackingMethod method;
    double maxMm, maxDeg;
  };
  for (const Expectation& e :
       {Expectation{TrackingMethod::Geomr, 0.5, 0.02}, Expectation{TrackingMethod::CvIcp, 3.0, 0.2},
        Expectation{TrackingMethod::CvRgbdIcp, 3.0, 0.2}}) {
    SCOPED_TRACE(std::string(trackingMethodName(e.method)));
    CameraTrackerOptions options;
    options.method = e.method;
    CameraTracker tracker(options);
    const TrackingResult first = tracker.track(a);
    EXPECT_FALSE(first.lost);
    EXPECT_LT(millimetres(first.cameraToWorld, RigidTransform::identity()), 1e-9);
    const TrackingResult second = tracker.track(b);
    ASSERT_FALSE(second.lost) << second.lostReason;
    EXPECT_LT(millimetres(second.cameraToWorld, motion), e.maxMm);
    EXPECT_LT(degrees(second.cameraToWorld, motion), e.maxDeg);
    EXPECT_EQ(tracker.volume().framesIntegrated(), 2u);
  }
}

TEST(CameraTracker, FrameFromAnotherSceneIsLostAndTrackingRecovers) {
  auto source = openSource("synth://table?seed=1&frames=30&width=320&height=240&noise=none");
  CameraTracker tracker;
  RigidTransform lastGood;
  for (std::size_t i = 0; i < 4; ++i) {
    const TrackingResult r = tracker.track(i == 0 ? source->read(0) : withoutPose(*source, i));
    ASSERT_FALSE(r.lost) << r.lostReason;
    lastGood = r.cameraToWorld;
  }
  const RgbdFrame next = source->read(4);

  // A 7-Scenes kitchen frame shown to the same camera (halved to its size).
  auto kitchen = openSource(test::sevenScenesDir());
  RgbdFrame other = next;
  other.cameraToWorld.reset();
  cv::Mat kitchenDepth = kitchen->read(0).depth;
  cv::Mat halved(next.depth.size(), CV_32FC1);
  for (int v = 0; v < halved.rows; ++v)
    for (int u = 0; u < halved.cols; ++u)
      halved.at<float>(v, u) = kitchenDepth.at<float>(2 * v, 2 * u);
  other.depth = halved;
  // The synthetic view upside down (the camera rolled by 180 degrees).
  RgbdFrame rolled = next;
  rolled.cameraToWorld.reset();
  rolled.depth = cv::Mat();  // not next's pixels
  rolled.color = cv::Mat();
  cv::flip(next.depth, rolled.depth, -1);
  cv::flip(next.color, rolled.color, -1);

  const std::size_t integrated = tracker.volume().framesIntegrated();
  for (const RgbdFrame* bad : {&other, &rolled}) {
    const TrackingResult r = tracker.track(*bad);
    EXPECT_TRUE(r.lost);
    EXPECT_FALSE(r.integrated);
    EXPECT_FALSE(r.lostReason.empty());
    EXPECT_EQ(r.lostReason.find('\n'), std::string::npos);
    EXPECT_LT(millimetres(r.cameraToWorld, lastGood), 1e-9) << "a lost frame keeps the last pose";
    EXPECT_EQ(tracker.volume().framesIntegrated(), integrated);
  }
  // The next frame of the sequence is tracked again from the last good pose.
  RgbdFrame resumed = next;
  resumed.cameraToWorld.reset();
  const TrackingResult r = tracker.track(resumed);
  ASSERT_FALSE(r.lost) << r.lostReason;
  EXPECT_LT(millimetres(r.cameraToWorld, *next.cameraToWorld), 2.0);
  EXPECT_LT(degrees(r.cameraToWorld, *next.cameraToWorld), 0.1);
}

TEST(CameraTracker, UnusableFramesAreLostOrClearErrors) {
  auto source = openSource("synth://table?seed=1&frames=30&width=160&height=120&noise=none");
  CameraTracker tracker;
  const RgbdFrame good = source->read(0);
  ASSERT_FALSE(tracker.track(good).lost);

  RgbdFrame empty = source->read(1);
  empty.depth.setTo(0.0f);
  TrackingResult r = tracker.track(empty);
  EXPECT_TRUE(r.lost);
  EXPECT_THAT(r.lostReason, HasSubstr("no valid depth"));
  RgbdFrame nan = source->read(1);
  nan.depth.setTo(std::numeric_limits<float>::quiet_NaN());
  r = tracker.track(nan);
  EXPECT_TRUE(r.lost);
  EXPECT_TRUE(r.cameraToWorld.matrix().allFinite());
  EXPECT_EQ(tracker.volume().framesIntegrated(), 1u);

  RgbdFrame noDepth = source->read(2);
  noDepth.depth.release();
  try {
    tracker.track(noDepth);
    ADD_FAILURE() << "no error without depth";
  } catch (const FrameError& e) {
    EXPECT_EQ(e.index(), 2u);
    EXPECT_THAT(e.what(), HasSubstr("no depth"));
  }
  auto larger = openSource("synth://table?seed=1&frames=30&width=320&height=240&noise=none");
  try {
    tracker.track(larger->read(3));
    ADD_FAILURE() << "no error for a frame of another size";
  } catch (const FrameError& e) {
    EXPECT_THAT(e.what(), HasSubstr("frame 3: depth is 320 x 240, expected 160 x 120"));
  }
  CameraTrackerOptions rgbd;
  rgbd.method = TrackingMethod::CvRgbd;
  CameraTracker colorTracker(rgbd);
  RgbdFrame noColor = source->read(0);
  noColor.color.release();
  EXPECT_THROW(colorTracker.track(noColor), FrameError);
}

TEST(CameraTracker, OptionsAndMethodNames) {
  EXPECT_NO_THROW(CameraTrackerOptions().validate());
  auto expectInvalid = [](auto change, const char* needle) {
    CameraTrackerOptions o;
    change(o);
    try {
      o.validate();
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const PreconditionError& e) {
      EXPECT_THAT(e.what(), HasSubstr(needle));
    }
  };
  expectInvalid([](CameraTrackerOptions& o) { o.iterations = {0, 0, 0}; }, "iterations");
  expectInvalid([](CameraTrackerOptions& o) { o.maxNormalAngleDeg = 0.0; }, "maxNormalAngleDeg");
  expectInvalid([](CameraTrackerOptions& o) { o.bilateralDiameter = 4; }, "bilateralDiameter");
  expectInvalid([](CameraTrackerOptions& o) { o.huberDelta = std::nan(""); }, "huberDelta");
  expectInvalid([](CameraTrackerOptions& o) { o.minDepth = 5.0; }, "depth range");
  expectInvalid([](CameraTrackerOptions& o) { o.volume.voxelSize = -1.0; }, "voxel size");
  expectInvalid([](CameraTrackerOptions& o) { o.modelWidth = 0; }, "modelWidth");
  for (TrackingMethod m : {TrackingMethod::Geomr, TrackingMethod::CvIcp, TrackingMethod::CvRgbd,
                           TrackingMethod::CvRgbdIcp}) {
    EXPECT_EQ(parseTrackingMethod(trackingMethodName(m)), m);
  }
  EXPECT_FALSE(parseTrackingMethod("kinfu"));
}

}  // namespace
}  // namespace geomr
