// `geomr render` end to end: the issue's scene file accepted unchanged, AOVs and stats written,
// bad scene files / missing meshes / no EGL give one-line errors and a non-zero exit code.

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;
using ::testing::HasSubstr;

/// The scene file of issue 5, with the source path filled in.
std::string issueScene(const std::string& source) {
  return "source: " + source + "        # any source string of SPEC section 2\n" +
         R"(frames: [0, 5]                # half-open
objects:
  - name: ball
    mesh: sphere              # primitive, or a file path
    radius: 0.15
    position: [0.1, 0.0, 1.2] # metres, world frame
    material: {base_color: [0.95, 0.95, 0.95], roughness: 0.1, metalness: 1.0}
real_surfaces:
  default: {roughness: 0.8, reflectance: 0.5, metalness: 0.0}
lights:
  - {type: directional, direction: [0.3, 1.0, 0.2], intensity: 3.0, shadows: true}
)";
}

TEST(CliRender, IssueSceneFileRendersFramesAovsAndStats) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 2);
  test::writeText(dir / "scene.yaml", issueScene(dir / "seq"));
  const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "out", "--aov", "--stats",
                         dir / "out/stats.json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  // frames: [0, 5] of a 2-frame copy: frames 0 and 1.
  for (int i = 0; i < 2; ++i) {
    const std::string n = "_00000" + std::to_string(i) + ".png";
    const cv::Mat frame = cv::imread(dir / ("out/frame" + n), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(frame.empty()) << i;
    EXPECT_EQ(frame.type(), CV_8UC3);
    const cv::Mat mask = cv::imread(dir / ("out/aov/virtual_mask" + n), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(mask.type(), CV_8UC1);
    EXPECT_EQ(mask.size(), frame.size());
    EXPECT_EQ(cv::imread(dir / ("out/aov/depth" + n), cv::IMREAD_UNCHANGED).type(), CV_16UC1);
    for (const char* aov : {"shadow", "normal", "albedo"}) {
      EXPECT_TRUE(fs::exists(dir / ("out/aov/" + std::string(aov) + n))) << aov;
    }
  }
  std::ifstream k(dir / "out/aov/intrinsics.json");
  const auto intrinsics = nlohmann::json::parse(k);
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy"}) {
    EXPECT_TRUE(intrinsics.contains(key)) << key;
  }
  std::ifstream s(dir / "out/stats.json");
  const auto stats = nlohmann::json::parse(s);
  EXPECT_EQ(stats["frames"], 2);
  for (const char* pass : {"shadows", "gbuffer", "lighting", "tonemap", "total"}) {
    EXPECT_GE(stats["gpu_ms_mean"][pass].get<double>(), 0.0) << pass;
  }
}

struct BadScene {
  const char* text;
  const char* expected;  ///< part of the one-line error
};

TEST(CliRender, BadSceneFilesNameTheLine) {
  test::TempDir dir;
  const BadScene cases[] = {
      {"source: x\nobjects:\n  - mesh: sphere\n    radius: 0.1\n    colour: [1, 0, 0]\n",
       "scene.yaml:5: objects[0]: unknown key 'colour'"},
      {"source: x\nobjects:\n  - mesh: sphere\n    radius: big\n",
       "scene.yaml:4: objects[0].radius: expected a number"},
      {"source: x\nlights:\n  - {type: laser}\n", "scene.yaml:3: lights[0].type: 'laser'"},
      {"source: x\nobjects:\n  - mesh: missing.obj\n", "missing.obj' does not exist"},
      {"source: x\nobjects: [\n", "scene.yaml:"},
      {"source: x\nframes: [3, 1]\n", "scene.yaml:2: scene.frames"},
      {"source: x\nobjects:\n  - mesh: sphere\n    material: {roughness: 2}\n",
       "scene.yaml:4: objects[0].material.roughness"},
  };
  for (const auto& c : cases) {
    test::writeText(dir / "scene.yaml", c.text);
    const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "out"});
    EXPECT_EQ(r.exitCode, 1) << c.text;
    EXPECT_THAT(r.err, HasSubstr(c.expected)) << c.text;
    EXPECT_THAT(r.err, ::testing::StartsWith("geomr: error:"));
  }
}

TEST(CliRender, NoEglIsAClearEnvironmentError) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 1);
  test::writeText(dir / "scene.yaml", issueScene(dir / "seq"));
  // glvnd finds no EGL vendor library: neither the device nor the surfaceless platform exists.
  setenv("__EGL_VENDOR_LIBRARY_FILENAMES", (dir / "none.json").c_str(), 1);
  const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "out"});
  unsetenv("__EGL_VENDOR_LIBRARY_FILENAMES");
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_THAT(r.err, HasSubstr("no headless OpenGL 4.5 context through EGL"));
}

}  // namespace
}  // namespace geomr
