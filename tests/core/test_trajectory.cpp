// TUM trajectories: a write/read round trip, strict reading of malformed files, association, and
// ATE / RPE against values derived by hand.

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/trajectory.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

RigidTransform pose(double angleDeg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  return {Eigen::AngleAxisd(angleDeg * M_PI / 180.0, axis.normalized()).toRotationMatrix(), t};
}

/// A wavy path: 40 poses, turning about a tilted axis, t = 10 + i / 30 seconds.
Trajectory wavyPath() {
  Trajectory path;
  for (int i = 0; i < 40; ++i) {
    const double s = i / 39.0;
    path.push_back({10.0 + i / 30.0, pose(60.0 * s, {0.2, 1.0, 0.1},
                                          {std::sin(3.0 * s), 0.3 * s, std::cos(2.0 * s)})});
  }
  return path;
}

TEST(Trajectory, WriteReadRoundTrip) {
  test::TempDir dir;
  const Trajectory path = wavyPath();
  writeTumTrajectory(dir / "t.txt", path);
  const Trajectory back = readTumTrajectory(dir / "t.txt");
  ASSERT_EQ(back.size(), path.size());
  for (std::size_t i = 0; i < path.size(); ++i) {
    EXPECT_NEAR(back[i].t, path[i].t, 1e-6);  // microseconds written
    EXPECT_LT(RigidTransform::translationDistance(back[i].cameraToWorld, path[i].cameraToWorld),
              1e-6);  // metres
    EXPECT_LT(RigidTransform::angularDistance(back[i].cameraToWorld, path[i].cameraToWorld), 1e-7);
  }
  // Atomic: only the file itself is left.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1u);
}

TEST(Trajectory, MalformedFilesNameFileAndLine) {
  test::TempDir dir;
  const std::string good = "0 0 0 0 0 0 0 1\n";
  auto expectError = [&](const std::string& text, const std::string& needle) {
    const std::string path = dir / "bad.txt";
    test::writeText(path, text);
    try {
      readTumTrajectory(path);
      ADD_FAILURE() << "no error for: " << text;
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr(needle)) << text;
      EXPECT_THAT(e.what(), HasSubstr("bad.txt")) << text;
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  };
  expectError("# header\n" + good + "1 0 0 0 0 0 1\n", "bad.txt':3: expected 8 numbers");
  expectError(good + "1 0 0 0 0 0 0 1 5\n", ":2: expected 8 numbers");
  expectError(good + "1 0 nan 0 0 0 0 1\n", ":2: 'nan' is not finite");
  expectError(good + "1 0 0 0 0 0 0 x\n", ":2: 'x' is not a number");
  expectError(good + "1 0 0 0 0 0 0.5 1\n", ":2: quaternion norm 1.11");
  expectError(good + "1 0 0 0 0 0 0 0\n", ":2: quaternion norm 0");
  expectError(good + "0 0 0 0 0 0 0 1\n", ":2: t does not increase");
  expectError(good + "1 1e9 0 0 0 0 0 1\n", ":2: translation");
  expectError("# only a comment\n\n", "holds no pose");
  expectError("", "holds no pose");
  EXPECT_THROW(readTumTrajectory(dir / "missing.txt"), InputError);
}

TEST(Trajectory, AssociationByTimestampAndFrameNumber) {
  // TUM's associate.py: nearest within 0.02 s, each pose once.
  Trajectory a, b;
  for (double t : {1.0, 1.1, 1.2, 1.3}) a.push_back({t, {}});
  for (double t : {0.985, 1.11, 1.125, 1.4}) b.push_back({t, {}});
  const auto pairs = associateTrajectories(a, b);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0], std::make_pair(std::size_t(0), std::size_t(0)));  // 0.015 s apart
  EXPECT_EQ(pairs[1], std::make_pair(std::size_t(1), std::size_t(1)));  // 1.11 beats 1.125
  TrajectoryAssociationOptions frames;
  frames.time = TrajectoryTime::FrameNumber;
  Trajectory c, d;
  for (double t : {50.0, 51.0, 52.0, 54.0}) c.push_back({t, {}});
  for (double t : {51.0, 52.0, 53.0, 54.0, 55.0}) d.push_back({t, {}});
  EXPECT_EQ(associateTrajectories(c, d, frames).size(), 3u);
}

TEST(Trajectory, AteIsZeroForARigidlyMovedCopy) {
  const Trajectory truth = wavyPath();
  const RigidTransform moved = pose(70.0, {1.0, -0.5, 2.0}, {3.0, -1.0, 0.5});
  Trajectory estimate = truth;
  for (auto& p : estimate) p.cameraToWorld = moved * p.cameraToWorld;
  const TrajectoryErrors e = evaluateTrajectory(estimate, truth);
  EXPECT_EQ(e.pairs, truth.size());
  EXPECT_LT(e.ateRmse, 1e-9);  // metres
  EXPECT_LT(e.ateMax, 1e-9);
  // The alignment undoes the motion; relative poses do not see it at all.
  EXPECT_LT(RigidTransform::angularDistance(e.alignment, moved.inverse()), 1e-9);
  EXPECT_LT(e.rpeTranslationRmse, 1e-9);
  EXPECT_LT(e.rpeRotationRmseDeg, 1e-7);
}

TEST(Trajectory, AteOfKnownNoise) {
  // Ground truth on the corners of squares in the plane z = 0; the estimate is off by +-sigma
  // along z with the sign x * y, which is uncorrelated with the positions: the best alignment
  // is the identity and every error is sigma (then moved rigidly, which ATE ignores).
  const double sigma = 0.004;
  Trajectory truth, estimate;
  const RigidTransform moved = pose(25.0, {0.0, 1.0, 1.0}, {0.2, 0.1, -0.3});
  int i = 0;
  for (double radius : {0.5, 1.0, 1.5}) {
    for (const auto& [x, y] :
         std::initializer_list<std::pair<int, int>>{{1, 1}, {1, -1}, {-1, -1}, {-1, 1}}) {
      const Eigen::Vector3d p(radius * x, radius * y, 0.0);
      truth.push_back({double(i), RigidTransform(Eigen::Matrix3d::Identity(), p)});
      estimate.push_back(
          {double(i), moved * RigidTransform(Eigen::Matrix3d::Identity(),
                                             p + Eigen::Vector3d(0, 0, sigma * x * y))});
      ++i;
    }
  }
  TrajectoryAssociationOptions frames;
  frames.time = TrajectoryTime::FrameNumber;
  const TrajectoryErrors e = evaluateTrajectory(estimate, truth, frames);
  EXPECT_NEAR(e.ateRmse, sigma, 1e-9);
  EXPECT_NEAR(e.ateMean, sigma, 1e-9);
  EXPECT_NEAR(e.ateMedian, sigma, 1e-9);
}

TEST(Trajectory, RpeOfKnownDrift) {
  // Steps of 0.1 m estimated as 0.11 m: 1 cm per frame. A camera turning 1 degree per frame
  // about its own axis that is estimated as still: 1 degree per frame.
  Trajectory truth, estimate, turning, still;
  for (int i = 0; i < 10; ++i) {
    truth.push_back({double(i), RigidTransform(Eigen::Matrix3d::Identity(), {0.1 * i, 0.0, 0.0})});
    estimate.push_back(
        {double(i), RigidTransform(Eigen::Matrix3d::Identity(), {0.11 * i, 0.0, 0.0})});
    turning.push_back({double(i), pose(1.0 * i, {0.0, 0.0, 1.0}, {1.0, 2.0, 3.0})});
    still.push_back({double(i), RigidTransform(Eigen::Matrix3d::Identity(), {1.0, 2.0, 3.0})});
  }
  const TrajectoryErrors drift = evaluateTrajectory(estimate, truth);
  EXPECT_EQ(drift.rpePairs, 9u);
  EXPECT_NEAR(drift.rpeTranslationRmse, 0.01, 1e-9);
  EXPECT_NEAR(drift.rpeTranslationMean, 0.01, 1e-9);
  EXPECT_NEAR(drift.rpeRotationRmseDeg, 0.0, 1e-9);
  const TrajectoryErrors turn = evaluateTrajectory(still, turning);
  EXPECT_NEAR(turn.rpeRotationRmseDeg, 1.0, 1e-9);
  EXPECT_NEAR(turn.rpeTranslationRmse, 0.0, 1e-9);
  EXPECT_NEAR(turn.ateRmse, 0.0, 1e-9);
}

TEST(Trajectory, EvaluationNeedsTwoAssociatedPoses) {
  const Trajectory a = {{0.0, {}}, {1.0, {}}};
  const Trajectory b = {{5.0, {}}, {6.0, {}}};
  EXPECT_THROW(evaluateTrajectory(a, b), InputError);
  TrajectoryAssociationOptions bad;
  bad.maxTimeDifference = -1.0;
  EXPECT_THROW(evaluateTrajectory(a, a, bad), PreconditionError);
  EXPECT_THROW(writeTumTrajectory("unused.txt", {{1.0, {}}, {1.0, {}}}), PreconditionError);
}

}  // namespace
}  // namespace geomr
