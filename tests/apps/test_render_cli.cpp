// `geomr render` end to end: the issue's scene file accepted unchanged, AOVs and stats written,
// bad scene files / missing meshes / no EGL give one-line errors and a non-zero exit code.

#include <cmath>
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
  return "source: " + source + "        # any source string of docs/design.md section 2\n" +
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

/// The scene file's render: {ambient_occlusion, reflections} switches reach the renderer: the
/// passes run (GPU time in the stats, the AO AOV) only when enabled.
TEST(CliRender, SceneFileSwitchesAmbientOcclusionAndReflections) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 1);
  for (const bool on : {true, false}) {
    const std::string flag = on ? "true" : "false";
    test::writeText(dir / "scene.yaml",
                    issueScene(dir / "seq") + "render: {ambient_occlusion: {enabled: " + flag +
                        ", radius: 0.2}, reflections: {enabled: " + flag + "}}\n");
    const fs::path out = dir / ("out_" + flag);
    const auto r =
        runCli({"render", dir / "scene.yaml", "--out", out, "--aov", "--stats", out / "s.json"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
    EXPECT_EQ(fs::exists(out / "aov/ao_000000.png"), on);
    const auto stats = nlohmann::json::parse(std::ifstream(out / "s.json"));
    EXPECT_EQ(stats["gpu_ms_mean"].contains("ao"), on);
    EXPECT_EQ(stats["gpu_ms_mean"].contains("reflections"), on);
  }
}

TEST(CliRender, EstimatedEnvironmentLightsTheMirrorBall) {
  // A mirror ball reflects the environment estimated from the frames: against a black
  // environment (type none) its pixels are far brighter.
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 2);
  // The demo's ball, on the kitchen table in front of the camera.
  const std::string base = "source: " + (dir / "seq") + R"(
objects:
  - {mesh: sphere, radius: 0.08, position: [-0.4357, -0.0392, 1.6766],
     material: {base_color: [0.95, 0.95, 0.95], roughness: 0.08, metalness: 1.0}}
lights:
  - {type: directional, direction: [0.3, 1.0, 0.2], intensity: 3.0, shadows: false}
)";
  test::writeText(
      dir / "est.yaml",
      base + "environment: {type: estimated, method: stitch+lut, size: 32, every: 1}\n");
  test::writeText(dir / "none.yaml", base + "environment: {type: none}\n");
  auto r = runCli({"render", dir / "est.yaml", "--out", dir / "est", "--aov", "--stats",
                   dir / "est/stats.json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  r = runCli({"render", dir / "none.yaml", "--out", dir / "none", "--aov"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat mask = cv::imread(dir / "est/aov/virtual_mask_000001.png", cv::IMREAD_UNCHANGED);
  const cv::Mat a = cv::imread(dir / "est/frame_000001.png"),
                b = cv::imread(dir / "none/frame_000001.png");
  ASSERT_GT(cv::countNonZero(mask), 500);
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  // The reflection brightens the ball well beyond the black environment's render.
  EXPECT_GT(cv::mean(diff, mask == 255)[0], 10.0);
  std::ifstream s(dir / "est/stats.json");
  const auto stats = nlohmann::json::parse(s);
  EXPECT_GT(stats["cpu_ms_mean"]["environment"].get<double>(), 0.0);

  // The same estimate on GL, in the renderer's context: the estimator's GL and CPU backends agree
  // within 1/255 (tests/environment), and the render must not suffer from sharing the context.
  test::writeText(dir / "gl.yaml", base +
                                       "environment: {type: estimated, method: stitch+lut, size: "
                                       "32, every: 1, backend: gl}\n");
  r = runCli({"render", dir / "gl.yaml", "--out", dir / "gl"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat g = cv::imread(dir / "gl/frame_000001.png");
  cv::absdiff(a, g, diff);
  // 8-bit display levels (measured: 0.09 on the ball, 0.002 over the frame; a GL estimate that
  // failed to reach the probe differs by more than 10 on the ball, as the check above shows).
  EXPECT_LT(cv::mean(diff, mask == 255)[0], 0.5);
  EXPECT_LT(cv::mean(diff)[0], 0.05);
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
      {"source: x\nenvironment:\n  type: estimated\n  method: crystal_ball\n",
       "scene.yaml:4: environment.method"},
      {"source: x\nenvironment: {type: estimated, backend: vulkan}\n",
       "scene.yaml:2: environment.backend"},
      {"source: x\nenvironment: {type: estimated, size: 100}\n",
       "scene.yaml:2: environment.size: expected a power of two"},
      {"source: x\nenvironment: {type: camera, every: 2}\n",
       "scene.yaml:2: environment: unknown key 'every'"},
      {"source: x\nconditioning:\n  map_to_color: true\n  filter: {radius: 4, sigma: 2}\n",
       "scene.yaml:4: conditioning.filter: unknown key 'sigma'"},
      {"source: x\nconditioning:\n  holes: {radius: 0}\n", "scene.yaml:3: conditioning.holes: "},
      {"source: x\nconditioning: {filter: {guide: infrared}}\n",
       "scene.yaml:2: conditioning.filter.guide: 'infrared' (expected depth or color)"},
      {"source: x\nnormals:\n  radius: 3\n  blending: {mode: fancy}\n",
       "scene.yaml:4: normals.blending.mode: 'fancy'"},
      {"source: x\nnormals:\n  method: sobel\n", "scene.yaml:3: normals.method: 'sobel'"},
      {"source: x\nnormals: {planes: {detect_every: 0}}\n", "scene.yaml:2: normals.planes: "},
      {"source: x\nnormals: {smoothness: 3}\n", "scene.yaml:2: normals: unknown key 'smoothness'"},
      {"source: x\nposes: guessed\n",
       "scene.yaml:2: scene.poses: 'guessed': expected given or estimate"},
      {"source: x\ncamera: {response: linear}\n",
       "scene.yaml:2: camera.response: 'linear' (expected srgb, srgb+knee or reinhard)"},
      {"source: x\ncamera: {camera_exposure: 0}\n", "scene.yaml:2: camera.camera_exposure"},
      {"source: x\ncamera: {knee: 0.5}\n", "scene.yaml:2: camera: unknown key 'knee'"},
      {"source: x\nrender: {ambient_occlusion: {radius: 20}}\n",
       "scene.yaml:2: render.ambient_occlusion.radius"},
      {"source: x\nrender: {reflections: {enabled: maybe}}\n",
       "scene.yaml:2: render.reflections.enabled"},
      {"source: x\nreal_surfaces:\n  regions: [{plane: floor}]\n",
       "real_surfaces.regions[0].plane: 'floor' (expected ground, largest or a rank 0..15"},
      {"source: x\nreal_surfaces:\n  regions: [{plane: 0, rect: [0, 0, 4, 4]}]\n",
       "real_surfaces.regions[0]: one of 'rect"},
  };
  for (const auto& c : cases) {
    test::writeText(dir / "scene.yaml", c.text);
    const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "out"});
    EXPECT_EQ(r.exitCode, 1) << c.text;
    EXPECT_THAT(r.err, HasSubstr(c.expected)) << c.text;
    EXPECT_THAT(r.err, ::testing::StartsWith("geomr: error:"));
  }
}

/// Mean absolute second difference along rows of `image` (any channels, 8 or 16 bit),
/// |f(u - 1) - 2 f(u) + f(u + 1)|, where all three are valid (non-zero) and within `jump` (in the
/// image's units) of each other: roughness with the surface's slope taken out.
double roughness(const cv::Mat& image, double jump) {
  cv::Mat f;
  image.convertTo(f, CV_32F);
  f = f.reshape(1, image.rows);
  const int c = image.channels();
  double sum = 0.0;
  long n = 0;
  for (int v = 0; v < f.rows; ++v) {
    for (int u = c; u + c < f.cols; ++u) {
      const float a = f.at<float>(v, u - c), b = f.at<float>(v, u), d = f.at<float>(v, u + c);
      if (a == 0.0f || b == 0.0f || d == 0.0f || std::abs(a - b) > jump || std::abs(d - b) > jump) {
        continue;
      }
      sum += std::abs(a - 2.0f * b + d);
      ++n;
    }
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

/// Share of the pixels valid in both uint16 depth images that differ by more than `mm`.
double shareMoved(const cv::Mat& a, const cv::Mat& b, int mm) {
  long both = 0, moved = 0;
  for (int v = 0; v < a.rows; ++v) {
    for (int u = 0; u < a.cols; ++u) {
      const int da = a.at<std::uint16_t>(v, u), db = b.at<std::uint16_t>(v, u);
      if (da == 0 || db == 0) continue;
      ++both;
      if (std::abs(da - db) > mm) ++moved;
    }
  }
  return both ? static_cast<double>(moved) / static_cast<double>(both) : 0.0;
}

TEST(CliRender, ConditioningAndNormalsSectionsReachThePipeline) {
  // Without the guided filter and the edge refinement the measured depth reaches the renderer as
  // the sensor gave it (the bundled 7-Scenes depth is registered: no warp, no crop), while the
  // filter moves most measured pixels by more than a millimetre. Without plane blending the real
  // normals keep the noise of the depth that the plane fit removes, so they come out rougher.
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 1);
  const std::string base = "source: " + (dir / "seq") + "\n";
  test::writeText(dir / "default.yaml", base);
  test::writeText(dir / "unfiltered.yaml",
                  base + "conditioning:\n  filter: {enabled: false}\n  refine: {enabled: false}\n");
  test::writeText(dir / "unblended.yaml", base + "normals:\n  blending: {mode: none}\n");
  for (const char* name : {"default", "unfiltered", "unblended"}) {
    const auto r =
        runCli({"render", dir / (std::string(name) + ".yaml"), "--out", dir / name, "--aov"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  const auto aov = [&](const char* run, const char* channel) {
    return cv::imread(dir / (std::string(run) + "/aov/" + channel + "_000000.png"),
                      cv::IMREAD_UNCHANGED);
  };
  const cv::Mat raw =
      cv::imread(dir / ("seq/" + test::frameName(0, "depth.png")), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(aov("unfiltered", "depth").size(), raw.size());
  EXPECT_LT(shareMoved(aov("unfiltered", "depth"), raw, 1), 0.001);
  EXPECT_GT(shareMoved(aov("default", "depth"), raw, 1), 0.1);       // measured: 24 %
  const double blended = roughness(aov("default", "normal"), 40.0);  // 8-bit normal units
  const double unblended = roughness(aov("unblended", "normal"), 40.0);
  EXPECT_GT(unblended, 1.15 * blended) << blended << ", " << unblended;  // measured: 1.27 times
}

TEST(CliRender, ARecordingWithoutPosesIsTrackedUnlessPosesAreGiven) {
  // Issue 14 item 5: the default is estimate for a source without poses (the camera is tracked
  // and the scene stays in the first frame's world), given when it has them; `poses: given` on
  // a recording without poses is bad input.
  test::TempDir dir;
  const std::string oni = test::dataPath("rgbd/oni/kinect-v1-12frames.oni");
  test::writeText(dir / "scene.yaml", "source: " + oni +
                                          "\nframes: [0, 3]\nobjects:\n  - mesh: sphere\n"
                                          "    radius: 0.1\n    position: [0, 0, 1.5]\n");
  const auto r =
      runCli({"render", dir / "scene.yaml", "--out", dir / "out", "--stats", dir / "s.json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(dir / "s.json"));
  EXPECT_EQ(stats["poses"], "estimate");
  EXPECT_TRUE(stats["cpu_ms_mean"].contains("tracking"));
  const auto given =
      runCli({"render", dir / "scene.yaml", "--out", dir / "given", "--poses", "given", "--quiet"});
  EXPECT_EQ(given.exitCode, 1);
  EXPECT_THAT(given.err, HasSubstr("has no poses (poses: given)"));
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
