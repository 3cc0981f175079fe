// `geomr track` end to end: a TUM trajectory whose t are frame numbers, stats with lost frames and
// the evaluation, and one-line errors for unusable input.

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "geomr/core/image_io.hpp"
#include "geomr/core/trajectory.hpp"
#include "geomr/sources/frame_source.hpp"
#include "json_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;
using ::testing::HasSubstr;

using test::readJson;

TEST(CliTrack, SyntheticSequenceGivesTrajectoryStatsAndEvaluation) {
  test::TempDir dir;
  // The first 8 of 30 frames sweeping 40 degrees: 1.4 degrees and 4 cm per frame.
  const std::string spec = "synth://table?seed=1&frames=30&width=160&height=120&noise=none";
  const auto r = runCli({"track", spec, "--out", dir / "t.txt", "--stats", dir / "s.json",
                         "--frames", "0:8", "--depth-filter", "none", "--eval", "-q"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << "--quiet: " << r.err;
  EXPECT_THAT(r.out, HasSubstr("ATE RMSE"));

  const Trajectory t = readTumTrajectory(dir / "t.txt");
  ASSERT_EQ(t.size(), 8u);
  auto source = openSource(spec);
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_DOUBLE_EQ(t[i].t, double(i));  // the synthetic source records no time
    // Even the coarse 160 x 120 view of exact depth tracks within 3 mm.
    EXPECT_LT(
        RigidTransform::translationDistance(t[i].cameraToWorld, *source->read(i).cameraToWorld),
        i == 0 ? 1e-6 : 0.003);
  }
  const nlohmann::json s = readJson(dir / "s.json");
  EXPECT_EQ(s["frames"], 8);
  EXPECT_EQ(s["lost_frames"], nlohmann::json::array());
  EXPECT_EQ(s["t"], "frame number");
  EXPECT_EQ(s["settings"]["method"], "geomr");
  EXPECT_EQ(s["settings"]["depth_filter"], "none");
  for (const char* stage : {"track", "integrate", "raycast"}) {
    EXPECT_GT(s["ms_per_frame"][stage].get<double>(), 0.0) << stage;
  }
  EXPECT_EQ(s["eval"]["pairs"], 8);
  EXPECT_LT(s["eval"]["ate_rmse_m"].get<double>(), 0.01);
  EXPECT_LT(s["eval"]["rpe_translation_rmse_m"].get<double>(), 0.01);
  std::size_t files = 0;  // atomic writes leave nothing else behind
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 2u);
}

TEST(CliTrack, LostFrameKeepsTheLastGoodPoseAndIsListed) {
  // Four 7-Scenes frames, the third without any depth; OpenCV's ICP odometry through the same
  // command.
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 4);
  writeImageAtomic(dir / ("seq/" + test::frameName(2, "depth.png")),
                   cv::Mat(480, 640, CV_16UC1, cv::Scalar(0)), false);
  const auto r = runCli({"track", dir / "seq", "--out", dir / "t.txt", "--stats", dir / "s.json",
                         "--method", "cv-icp", "--frames", "1:4"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("frame 2 lost: no valid depth"));
  const Trajectory t = readTumTrajectory(dir / "t.txt");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].t, 1.0);  // frame numbers of the range
  EXPECT_DOUBLE_EQ(t[2].t, 3.0);
  const RigidTransform pose1 = readTransformFile(dir / ("seq/" + test::frameName(1, "pose.txt")));
  EXPECT_LT(RigidTransform::translationDistance(t[0].cameraToWorld, pose1), 1e-6);
  EXPECT_EQ(t[1].cameraToWorld.matrix(), t[0].cameraToWorld.matrix());
  const nlohmann::json s = readJson(dir / "s.json");
  EXPECT_EQ(s["lost_frames"], nlohmann::json::array({2}));
  EXPECT_EQ(s["settings"]["method"], "cv-icp");
  EXPECT_EQ(s["ms_per_frame"]["raycast"], 0.0);  // no model view for frame-to-frame odometry
}

TEST(CliTrack, ErrorsAreOneLine) {
  test::TempDir dir;
  auto expectError = [&](std::vector<std::string> args, int code, const std::string& needle) {
    const auto r = runCli(args);
    EXPECT_EQ(r.exitCode, code) << r.err;
    EXPECT_THAT(r.err, HasSubstr(needle));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir / "t.txt"));
  };
  const std::string kitchen = test::sevenScenesDir();
  expectError({"track", kitchen, "--out", dir / "t.txt", "--method", "kinfu"}, 2, "--method");
  // Out-of-range options are usage errors naming the flag and its range (issue 18 item 8).
  expectError({"track", kitchen, "--out", dir / "t.txt", "--voxel", "-0.01"}, 2,
              "--voxel: -0.01 is out of range (expected 0.0001 to 10 m)");
  expectError({"track", kitchen, "--out", dir / "t.txt", "--icp-angle", "120"}, 2,
              "--icp-angle: 120 is out of range (expected 0.001 to 90 degrees)");
  expectError({"track", kitchen, "--out", dir / "t.txt", "--huber", "0"}, 2, "huberDelta");
  expectError({"track", kitchen, "--out", dir / "t.txt", "--frames", "20:30"}, 1, "out of range");
  // An OpenNI2 recording has no ground truth to evaluate against.
  expectError({"track", test::dataPath("rgbd/oni/kinect-v1-12frames.oni"), "--out", dir / "t.txt",
               "--eval"},
              1, "no ground-truth poses");
  expectError(
      {"track", kitchen, "--out", dir / "t.txt", "--stats", dir / "no/s.json"}, 1,
      "--stats '" + (dir / "no/s.json") + "': folder '" + (dir / "no") + "' does not exist");
}

TEST(CliTrack, ItsTrajectoryGivesARecordingWithoutPosesToFuse) {
  // The .oni recording has no poses; `geomr track` estimates them and `--trajectory` hands them
  // to fuse and info (issue 14 item 5), matched by timestamp.
  test::TempDir dir;
  const std::string oni = test::dataPath("rgbd/oni/kinect-v1-12frames.oni");
  const auto tracked = runCli({"track", oni, "--out", dir / "t.txt", "--quiet"});
  ASSERT_EQ(tracked.exitCode, 0) << tracked.err;
  const Trajectory t = readTumTrajectory(dir / "t.txt");
  auto source = openSource(oni);
  ASSERT_EQ(t.size(), *source->info().frameCount);
  EXPECT_DOUBLE_EQ(t[0].t, source->next()->timestamp);  // seconds, not frame numbers

  const auto info = runCli({"info", oni, "--trajectory", dir / "t.txt", "--json"});
  ASSERT_EQ(info.exitCode, 0) << info.err;
  const nlohmann::json j = nlohmann::json::parse(info.out);
  EXPECT_TRUE(j["has_poses"].get<bool>());
  EXPECT_TRUE(j["has_timestamps"].get<bool>());
  const auto fused =
      runCli({"fuse", oni, "--trajectory", dir / "t.txt", "--out", dir / "m.ply", "--quiet"});
  EXPECT_EQ(fused.exitCode, 0) << fused.err;
  EXPECT_TRUE(fs::exists(dir / "m.ply"));
  // A trajectory that covers only some frames: the others are bad frames, named.
  writeTumTrajectory(dir / "short.txt", Trajectory(t.begin(), t.begin() + 3));
  const auto partial =
      runCli({"fuse", oni, "--trajectory", dir / "short.txt", "--out", dir / "p.ply"});
  EXPECT_EQ(partial.exitCode, 1);
  EXPECT_THAT(partial.err, HasSubstr("frame 3: trajectory '" + (dir / "short.txt") +
                                     "' has no pose within 0.02 s of its timestamp"));
  EXPECT_EQ(runCli({"fuse", oni, "--trajectory", dir / "short.txt", "--out", dir / "p.ply",
                    "--skip-bad-frames", "--quiet"})
                .exitCode,
            0);
}

}  // namespace
}  // namespace geomr
