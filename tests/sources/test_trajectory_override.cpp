// Poses from a trajectory file (SourceOverrides::trajectory, `--trajectory FILE`): matched by
// frame number or by timestamp within 0.02, a frame without a pose is a bad frame.

#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/trajectory.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
using ::testing::HasSubstr;

/// A pose 1 m along x from the origin, turned by `degrees` about y: unlike any 7-Scenes pose.
RigidTransform marker(double degrees) {
  return RigidTransform(
      Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix(),
      Eigen::Vector3d(1.0, 0.0, 0.0));
}

std::string frameErrorOf(FrameSource& source, std::size_t index) {
  try {
    source.read(index);
  } catch (const FrameError& e) {
    EXPECT_EQ(e.index(), index);
    return e.what();
  }
  ADD_FAILURE() << "no FrameError for frame " << index;
  return {};
}

TEST(TrajectoryOverride, FramesWithoutTimestampsTakeThePoseOfTheirFrameNumber) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 4);
  auto source = openSource(dir / "seq");
  ASSERT_FALSE(source->info().hasTimestamps);
  SourceOverrides o;
  // Frame 1 within the tolerance (t = 1.015), frame 3 outside it (3.05), frame 2 absent.
  o.trajectory = Trajectory{{0.0, marker(10)}, {1.015, marker(20)}, {3.05, marker(30)}};
  o.trajectoryName = "t.txt";
  source->applyOverrides(o);
  EXPECT_TRUE(source->info().hasPoses);
  const RgbdFrame f1 = source->read(1);
  ASSERT_TRUE(f1.cameraToWorld);
  EXPECT_TRUE(f1.cameraToWorld->matrix().isApprox(marker(20).matrix(), 1e-12));
  EXPECT_TRUE(source->read(0).cameraToWorld->matrix().isApprox(marker(10).matrix(), 1e-12));
  EXPECT_THAT(
      frameErrorOf(*source, 2),
      HasSubstr("frame 2: trajectory 't.txt' has no pose within 0.02 of its frame number 2"));
  EXPECT_THAT(frameErrorOf(*source, 3), HasSubstr("of its frame number 3"));
  // --skip-bad-frames goes on past them.
  ReadOptions skip;
  skip.skipBadFrames = true;
  source->seek(0);
  EXPECT_EQ(readFrames(*source, skip, [](const RgbdFrame&) { return true; }).framesSkipped, 2u);
}

TEST(TrajectoryOverride, RecordingsAreMatchedByTimestamp) {
  // The .oni recording has no poses and records timestamps (seconds of the device clock).
  auto source = openSource(test::dataPath("rgbd/oni/kinect-v1-12frames.oni"));
  ASSERT_TRUE(source->info().hasTimestamps);
  ASSERT_FALSE(source->info().hasPoses);
  const double t0 = source->next()->timestamp, t1 = source->next()->timestamp;
  ASSERT_GT(t1 - t0, 0.025);  // 30 fps: 33 ms apart, so 0.01 s off still picks the right one
  source = openSource(test::dataPath("rgbd/oni/kinect-v1-12frames.oni"));
  SourceOverrides o;
  o.trajectory = Trajectory{{t0 - 0.01, marker(5)}, {t1 + 0.01, marker(6)}};
  o.trajectoryName = "oni.txt";
  source->applyOverrides(o);
  EXPECT_TRUE(source->info().hasPoses);
  EXPECT_TRUE(source->next()->cameraToWorld->matrix().isApprox(marker(5).matrix(), 1e-12));
  EXPECT_TRUE(source->next()->cameraToWorld->matrix().isApprox(marker(6).matrix(), 1e-12));
  try {
    source->next();
    ADD_FAILURE() << "frame 2 has no pose";
  } catch (const FrameError& e) {
    EXPECT_THAT(e.what(), HasSubstr("frame 2: trajectory 'oni.txt' has no pose within 0.02 s of "
                                    "its timestamp"));
  }
}

}  // namespace
}  // namespace geomr
