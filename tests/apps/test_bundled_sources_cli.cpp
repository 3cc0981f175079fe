// The bundled single frames (NYU Depth v2 with its lens distortion, TUM, SUN RGB-D) through every
// command that takes a source: each runs to the end and writes what its --help promises.

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "json_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;

using test::readJson;

/// The face count of a PLY's header.
long plyFaces(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line != "end_header") {
    if (line.rfind("element face ", 0) == 0) return std::stol(line.substr(13));
  }
  return -1;
}

class BundledFrame : public ::testing::TestWithParam<const char*> {
 protected:
  std::string source() const { return test::dataPath(std::string("rgbd/single/") + GetParam()); }
  test::TempDir dir;
};

TEST_P(BundledFrame, InfoAndCondition) {
  ASSERT_EQ(runCli({"info", source()}).exitCode, 0);
  const auto r = runCli({"condition", source(), "--out", dir / "c"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  for (const char* f : {"depth_000000.png", "valid_000000.png", "color_000000.png",
                        "normals_000000.exr", "planes_000000.json", "stats.json"}) {
    EXPECT_TRUE(fs::exists(dir / (std::string("c/") + f))) << f;
  }
  // Conditioned frames are pinhole (the NYU colour lens is undistorted, docs/design.md section 3).
  const auto k = readJson(dir / "c/intrinsics.json");
  EXPECT_FALSE(k.contains("distortion")) << k.dump();
  const cv::Mat colour = cv::imread(dir / "c/color_000000.png");
  EXPECT_EQ(colour.cols, k["width"].get<int>());
  EXPECT_EQ(colour.rows, k["height"].get<int>());
}

TEST_P(BundledFrame, NormalsEval) {
  const auto r = runCli({"normals-eval", source(), "--out", dir / "n"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "n/report.json"));
}

TEST_P(BundledFrame, EnvironmentFromTheOneFrame) {
  // A single frame defines the world (identity pose), so stitching accepts it.
  const auto r = runCli({"env", source(), "--out", dir / "e", "--size", "64"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const double coverage = readJson(dir / "e/stats.json")["coverage"].get<double>();
  // A 640 x 480 Kinect frame spans about 62 x 49 degrees: about 7 % of the sphere, less after the
  // crop to the depth's field of view.
  EXPECT_GT(coverage, 0.02);
  EXPECT_LT(coverage, 0.08);
}

TEST_P(BundledFrame, Fuse) {
  const auto r = runCli({"fuse", source(), "--out", dir / "m.ply"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_GT(plyFaces(dir / "m.ply"), 10000);
}

TEST_P(BundledFrame, RenderAVirtualBall) {
  test::writeText(dir / "scene.yaml", "source: " + source() + R"(
objects:
  - {mesh: sphere, radius: 0.1, position: [0.0, 0.0, 1.0], material: {base_color: [0.9, 0.1, 0.1]}}
lights:
  - {type: directional, direction: [0.3, 1.0, 0.2], intensity: 3.0, shadows: true}
)");
  const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "r", "--aov"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat mask = cv::imread(dir / "r/aov/virtual_mask_000000.png", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(mask.empty());
  // The ball, 1 m ahead on the optical axis, covers a disc around the image centre.
  EXPECT_GT(mask.at<uchar>(mask.rows / 2, mask.cols / 2), 0);
  EXPECT_TRUE(fs::exists(dir / "r/frame_000000.png"));
}

INSTANTIATE_TEST_SUITE_P(Cli, BundledFrame, ::testing::Values("nyu", "tum", "sun"));

}  // namespace
}  // namespace geomr
