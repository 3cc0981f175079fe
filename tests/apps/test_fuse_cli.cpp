// `geomr fuse` end to end on the bundled 7-Scenes frames: a valid PLY, a stats JSON that agrees
// with it, and one-line errors for unusable input.

#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geomr/mesh/ply.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;
using ::testing::HasSubstr;

TEST(CliFuse, BundledFramesGiveAColouredMeshAndStats) {
  test::TempDir dir;
  const auto r = runCli({"fuse", test::sevenScenesDir(), "--out", dir / "mesh.ply", "--stats",
                         dir / "stats.json", "--voxel", "0.02", "--frames", "0:8", "-q"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << "--quiet: " << r.err;
  const Mesh mesh = readPly(dir / "mesh.ply");
  ASSERT_GT(mesh.triangleCount(), 5000u);
  ASSERT_TRUE(mesh.hasColors());
  // The kitchen seen by the first 8 frames lies within 4.5 m (max depth 4 m) of their cameras,
  // all within a few decimetres of each other.
  const Eigen::Vector3f camera0 =
      readTransformFile(test::sevenScenesDir() + "/" + test::frameName(0, "pose.txt"))
          .translation()
          .cast<float>();
  for (const auto& v : mesh.positions) ASSERT_LT((v - camera0).norm(), 4.5f);

  std::ifstream in(dir / "stats.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 8);
  EXPECT_EQ(s["depth"], "raw");
  EXPECT_DOUBLE_EQ(s["voxel_size_m"].get<double>(), 0.02);
  EXPECT_DOUBLE_EQ(s["truncation_m"].get<double>(), 0.08);  // 4 voxels by default
  EXPECT_EQ(s["mesh"]["triangles"], mesh.triangleCount());
  EXPECT_EQ(s["mesh"]["vertices"], mesh.positions.size());
  EXPECT_GT(s["ms_per_frame"]["integrate"].get<double>(), 0.0);
  EXPECT_GT(s["memory"]["active_voxels"].get<double>(), 0.0);
  EXPECT_GT(s["memory"]["grid_bytes"].get<double>(),
            4.0 * s["memory"]["active_voxels"].get<double>());
  EXPECT_GE(s["memory"]["peak_rss_bytes"].get<double>(), s["memory"]["grid_bytes"].get<double>());
  // Atomic writes leave no temporary files behind.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 2u);
}

TEST(CliFuse, ErrorsAreOneLine) {
  test::TempDir dir;
  auto expectError = [&](std::vector<std::string> args, const std::string& needle) {
    const auto r = runCli(args);
    EXPECT_EQ(r.exitCode, 1) << r.err;
    EXPECT_THAT(r.err, HasSubstr(needle));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir / "m.ply"));
  };
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--voxel", "-0.01"},
              "voxel size");
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--trunc", "0.001"},
              "truncation");
  // An OpenNI2 recording has no poses.
  expectError({"fuse", test::dataPath("rgbd/oni/kinect-v1-12frames.oni"), "--out", dir / "m.ply"},
              "no camera poses");
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--frames", "20:30"},
              "out of range");
}

TEST(CliFuse, BadPoseStopsUnlessSkipped) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 3);
  test::writeText(dir / ("seq/" + test::frameName(1, "pose.txt")),
                  "1 0 0 0\n0 1 0 0\n0 0 1 nan\n0 0 0 1\n");
  const auto stop = runCli({"fuse", dir / "seq", "--out", dir / "m.ply", "--voxel", "0.03"});
  EXPECT_EQ(stop.exitCode, 1);
  EXPECT_THAT(stop.err, HasSubstr("frame 1"));
  const auto skip = runCli({"fuse", dir / "seq", "--out", dir / "m.ply", "--voxel", "0.03",
                            "--skip-bad-frames", "--stats", dir / "s.json"});
  ASSERT_EQ(skip.exitCode, 0) << skip.err;
  std::ifstream in(dir / "s.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 2);
  EXPECT_EQ(s["frames_skipped"], 1);
}

}  // namespace
}  // namespace geomr
