// The outputs people composite with (issue 17 section 5) and the camera response flags (section
// 1): `--format exr` frames and float AOVs, `--fps` of the MP4, `--response` on render and live.
//
// References: the depth AOV against the bundled 7-Scenes depth PNG / 1000 (its depth scale) with
// every conditioning stage that changes depth turned off, so the conditioned depth is the sensor's;
// the linear composite over real pixels no virtual object touches against the camera pixel's
// radiance under the response, computed here from the formulas of
// lighting/camera_response.hpp's header (IEC 61966-2-1 sRGB decoding, then L = c / e for srgb,
// L = c / (1 + 1/W - c) / e for reinhard); the MP4's rate from its own boxes (ISO/IEC 14496-12:
// the track's `mdhd` timescale over the `stts` sample duration), as the test links no video
// decoder.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geomr/core/image_io.hpp"
#include "json_support.hpp"
#include "mp4_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::mp4FrameRate;
using test::runCli;
using ::testing::HasSubstr;

/// A sphere on the kitchen table of the bundled 7-Scenes frames, real surfaces shadow-only, a
/// display exposure of 2, and conditioning that leaves the measured depth and the colour image as
/// the sensor gave them (registered: no warp; no crop, edge refinement, hole filling or filter).
/// Only the constant environment lights it, so the shadow-only ratio of a real pixel away from
/// the sphere is ambient / ambient = 1 exactly (with a directional light it compares the
/// G-Buffer's 24-bit octahedral normal with the float original one: measured up to 0.8 % off).
std::string sceneFile(const std::string& source) {
  return "source: " + source + R"(
objects:
  - {mesh: sphere, radius: 0.08, position: [-0.4357, -0.0392, 1.6766],
     material: {base_color: [0.9, 0.2, 0.1], roughness: 0.4}}
real_surfaces:
  default: {mode: shadow_only}
environment: {type: constant, radiance: [0.3, 0.3, 0.3]}
render: {exposure: 2.0}
conditioning:
  crop: {enabled: false}
  refine: {enabled: false}
  holes: {enabled: false}
  filter: {enabled: false}
)";
}

/// IEC 61966-2-1 sRGB decoding of an 8-bit level (fractional levels between, clamped to [0, 255]).
double srgbDecode(double level) {
  const double c = std::clamp(level, 0.0, 255.0) / 255.0;
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

/// The pixel rectangle of the virtual mask (> 0.5) grown by `margin` pixels: outside it no virtual
/// object, soft occlusion edge or FXAA touches the frame.
cv::Rect virtualBox(const cv::Mat& mask, int margin) {
  int x0 = mask.cols, y0 = mask.rows, x1 = -1, y1 = -1;
  for (int v = 0; v < mask.rows; ++v) {
    for (int u = 0; u < mask.cols; ++u) {
      if (mask.at<float>(v, u) <= 0.5f) continue;
      x0 = std::min(x0, u), y0 = std::min(y0, v), x1 = std::max(x1, u), y1 = std::max(y1, v);
    }
  }
  if (x1 < 0) return {};
  return cv::Rect(cv::Point(x0 - margin, y0 - margin), cv::Point(x1 + margin + 1, y1 + margin + 1));
}

/// One line on stderr, exit code 2.
void expectUsageError(const test::CliResult& r, const std::string& flag) {
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr(flag));
}

class CliRenderOutputs : public ::testing::Test {
 protected:
  void SetUp() override {
    test::copySevenScenes(dir / "seq", 2);
    test::writeText(dir / "scene.yaml", sceneFile(dir / "seq"));
  }

  /// Colour pixel (u, v) of 7-Scenes frame 0 (RGB), decoded by the reader the source uses.
  cv::Vec3b cameraPixel(int u, int v) {
    if (mColor.empty()) mColor = readColorImage(dir / ("seq/" + test::frameName(0, "color.jpg")));
    return mColor.at<cv::Vec3b>(v, u);
  }

  /// Over every pixel outside the virtual box (shadow ratio 1), the composite EXR of frame 0 in
  /// `out` against `radiance` (the inverse response: linear display value c in [0, 1] to
  /// radiance) of the camera pixel p: within radiance(decode(p -+ 0.5)), so that the EXR shows
  /// the camera's pixel again through the response and 8-bit sRGB encoding (the GPU decodes sRGB
  /// to about 1e-3: measured up to 0.3 levels on llvmpipe), widened by the 2^-11 relative
  /// rounding of the RGBA16F lighting target. Returns the pixels compared.
  template <typename Radiance>
  long expectCameraRadiance(const std::string& out, Radiance&& radiance) {
    const cv::Mat hdr = readFloatImage(dir / (out + "/frame_000000.exr"));
    const cv::Mat mask = readFloatImage(dir / (out + "/aov/virtual_mask_000000.exr"));
    const cv::Mat shadow = readFloatImage(dir / (out + "/aov/shadow_000000.exr"));
    const cv::Rect box = virtualBox(mask, 8);
    EXPECT_GT(box.area(), 0) << "the sphere is not in view";
    EXPECT_EQ(hdr.size(), cameraImageSize());
    long compared = 0, wrong = 0;
    double worst = 0.0;
    std::string worstAt;
    for (int v = 0; v < hdr.rows; ++v) {
      for (int u = 0; u < hdr.cols; ++u) {
        if (box.contains({u, v}) || shadow.at<float>(v, u) != 1.0f) continue;
        const cv::Vec3b pixel = cameraPixel(u, v);
        for (int c = 0; c < 3; ++c) {
          const double value = hdr.at<cv::Vec3f>(v, u)[c];
          const double expected = radiance(srgbDecode(pixel[c]));
          const double bound = value > expected ? radiance(srgbDecode(pixel[c] + 0.5)) * 1.001
                                                : radiance(srgbDecode(pixel[c] - 0.5)) * 0.999;
          // 0 at the expected radiance, 1 at the bound (half a level).
          const double share = value == expected ? 0.0 : (value - expected) / (bound - expected);
          if (share > worst) {
            worst = share;
            worstAt = "pixel (" + std::to_string(u) + ", " + std::to_string(v) + ") channel " +
                      std::to_string(c) + ": " + std::to_string(hdr.at<cv::Vec3f>(v, u)[c]) +
                      ", expected " + std::to_string(expected) + " from " +
                      std::to_string(pixel[c]);
          }
          if (share > 1.0) ++wrong;
        }
        ++compared;
      }
    }
    EXPECT_EQ(wrong, 0) << "of " << compared << "; worst " << worst << " x half a level at "
                        << worstAt;
    return compared;
  }

  cv::Size cameraImageSize() {
    cameraPixel(0, 0);
    return mColor.size();
  }

  test::TempDir dir;
  cv::Mat mColor;
};

TEST_F(CliRenderOutputs, ExrFramesAndAovsAreFloatWithDepthInMetres) {
  const auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "exr", "--format", "exr",
                         "--aov", "--stats", dir / "exr/stats.json", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  for (const char* n : {"_000000", "_000001"}) {
    const std::string frame = "exr/frame" + std::string(n);
    EXPECT_FALSE(fs::exists(dir / (frame + ".png"))) << n;
    EXPECT_EQ(readFloatImage(dir / (frame + ".exr")).type(), CV_32FC3) << n;
    for (const char* aov : {"depth", "shadow", "virtual_mask"}) {
      EXPECT_EQ(readFloatImage(dir / ("exr/aov/" + std::string(aov) + n + ".exr")).type(), CV_32FC1)
          << aov << n;
    }
    for (const char* aov : {"normal", "albedo"}) {
      EXPECT_EQ(readFloatImage(dir / ("exr/aov/" + std::string(aov) + n + ".exr")).type(), CV_32FC3)
          << aov << n;
    }
    const std::string ao = dir / ("exr/aov/ao" + std::string(n) + ".exr");
    if (fs::exists(ao)) {  // where ambient occlusion is computed
      EXPECT_EQ(readFloatImage(ao).type(), CV_32FC1);
    }
  }

  for (const auto& e : fs::recursive_directory_iterator(dir / "exr")) {  // all renamed into place
    EXPECT_EQ(e.path().filename().string().find("partial"), std::string::npos) << e.path();
  }

  // Depth: the sensor's millimetres / 1000 wherever it measured, 0 where it did not (away from
  // the sphere, which covers real pixels with its own depth).
  const cv::Mat depth = readFloatImage(dir / "exr/aov/depth_000000.exr");
  const cv::Mat raw =
      cv::imread(dir / ("seq/" + test::frameName(0, "depth.png")), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.size(), raw.size());
  const cv::Rect box = virtualBox(readFloatImage(dir / "exr/aov/virtual_mask_000000.exr"), 8);
  long measured = 0, wrong = 0;
  for (int v = 0; v < raw.rows; ++v) {
    for (int u = 0; u < raw.cols; ++u) {
      if (box.contains({u, v})) continue;
      const std::uint16_t mm = raw.at<std::uint16_t>(v, u);
      const double metres = mm == 65535 ? 0.0 : mm / 1000.0;  // 7-Scenes: 65535 = no depth
      if (metres > 0.0) ++measured;
      if (std::abs(depth.at<float>(v, u) - metres) > 1e-6) ++wrong;  // float rounding
    }
  }
  EXPECT_GT(measured, raw.total() / 2);
  EXPECT_EQ(wrong, 0);
  const double centre = raw.at<std::uint16_t>(240, 320) / 1000.0;
  ASSERT_GT(centre, 0.5);
  ASSERT_LT(centre, 10.0);
  EXPECT_NEAR(depth.at<float>(240, 320), centre, 1e-6);

  // The composite is HDR x the display exposure (2 here): an untouched real pixel is the camera
  // pixel's radiance under the default response, srgb with camera exposure 1 (L = c).
  const nlohmann::json stats = test::readJson(dir / "exr/stats.json");
  EXPECT_EQ(stats["per_frame"][0]["exposure"], 2.0);
  EXPECT_EQ(stats["camera"]["response"], "srgb");
  EXPECT_EQ(stats["camera"]["camera_exposure"], 1.0);
  EXPECT_GT(expectCameraRadiance("exr", [](double c) { return c; }), 100000);
}

TEST_F(CliRenderOutputs, ResponseFlagsSetTheCurveAndReachTheStats) {
  // Reinhard with white W = 4 and camera exposure e = 0.5: L = c / (1 + 1/W - c) / e, so a
  // saturated pixel is W / e = 8 and mid grey 0.5 is 0.5 / 0.75 / 0.5 = 1.33 (srgb: 0.5).
  const auto r =
      runCli({"render", dir / "scene.yaml", "--out", dir / "reinhard", "--frames", "0:1",
              "--format", "exr", "--aov", "--response", "reinhard", "--white", "4",
              "--camera-exposure", "0.5", "--stats", dir / "reinhard/stats.json", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json stats = test::readJson(dir / "reinhard/stats.json");
  EXPECT_EQ(stats["camera"]["response"], "reinhard");
  EXPECT_EQ(stats["camera"]["white"], 4.0);
  EXPECT_EQ(stats["camera"]["camera_exposure"], 0.5);
  EXPECT_GT(
      expectCameraRadiance("reinhard", [](double c) { return c / (1.0 + 1.0 / 4.0 - c) / 0.5; }),
      100000);
}

TEST_F(CliRenderOutputs, ResponseFlagsReplaceOnlyTheirFieldsOfTheSceneFile) {
  test::writeText(dir / "camera.yaml", sceneFile(dir / "seq") +
                                           "camera: {response: reinhard, camera_exposure: 2, "
                                           "white: 4}\n");
  const auto r = runCli({"render", dir / "camera.yaml", "--out", dir / "c", "--frames", "0:1",
                         "--response", "srgb", "--stats", dir / "c/stats.json", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json camera = test::readJson(dir / "c/stats.json")["camera"];
  EXPECT_EQ(camera["response"], "srgb");
  EXPECT_EQ(camera["camera_exposure"], 2.0);
  EXPECT_EQ(camera["white"], 4.0);
}

TEST_F(CliRenderOutputs, PngStaysTheDefaultWithTodaysNames) {
  const auto r = runCli(
      {"render", dir / "scene.yaml", "--out", dir / "png", "--frames", "0:1", "--aov", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(cv::imread(dir / "png/frame_000000.png", cv::IMREAD_UNCHANGED).type(), CV_8UC3);
  EXPECT_EQ(cv::imread(dir / "png/aov/depth_000000.png", cv::IMREAD_UNCHANGED).type(), CV_16UC1);
  for (const char* aov : {"virtual_mask", "shadow", "normal", "albedo"}) {
    EXPECT_TRUE(fs::exists(dir / ("png/aov/" + std::string(aov) + "_000000.png"))) << aov;
  }
  for (const auto& e : fs::recursive_directory_iterator(dir / "png")) {
    EXPECT_NE(e.path().extension(), ".exr") << e.path();
  }
  const std::string ao = dir / "png/aov/ao_000000.png";
  if (fs::exists(ao)) {
    EXPECT_EQ(cv::imread(ao, cv::IMREAD_UNCHANGED).type(), CV_8UC1);
  }
}

TEST_F(CliRenderOutputs, FpsLandsInTheMp4AndDefaultsToTheSourceRate) {
  auto r = runCli({"render", dir / "scene.yaml", "--out", dir / "a", "--video", dir / "a/v.mp4",
                   "--fps", "12", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(mp4FrameRate(dir / "a/v.mp4"), 12.0);
  r = runCli(
      {"render", dir / "scene.yaml", "--out", dir / "b", "--video", dir / "b/v.mp4", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(mp4FrameRate(dir / "b/v.mp4"), 30.0);  // Kinect v1, as 7-Scenes was recorded
}

TEST_F(CliRenderOutputs, BadValuesAreOneLineUsageErrors) {
  const std::string scene = dir / "scene.yaml", out = dir / "out";
  const std::pair<const char*, const char*> cases[] = {
      {"--fps", "0"},        {"--fps", "nan"},           {"--fps", "1000"}, {"--format", "tiff"},
      {"--response", "log"}, {"--camera-exposure", "0"}, {"--white", "-1"}, {"--white", "x"},
  };
  for (const auto& [flag, value] : cases) {
    expectUsageError(runCli({"render", scene, "--out", out, flag, value}),
                     std::string(flag) + ": ");
  }
  expectUsageError(runCli({"demo", "--out", out, "--fps", "0"}), "--fps: ");
  const std::string oni = test::dataPath("rgbd/oni/kinect-v1-12frames.oni");
  expectUsageError(runCli({"live", oni, "--no-window", "--response", "gamma"}), "--response: ");
  expectUsageError(runCli({"live", oni, "--no-window", "--out", out, "--format", "exr"}),
                   "--format: exr needs --frames-out");
  EXPECT_FALSE(fs::exists(out));
}

TEST(CliLiveOutputs, ResponseAndExrFramesOfALiveSession) {
  test::TempDir dir;
  const std::string oni = test::dataPath("rgbd/oni/kinect-v1-12frames.oni");
  const auto r = runCli({"live", oni, "--no-window", "--frames", "0:2", "--out", dir / "out",
                         "--frames-out", "--format", "exr", "--response", "srgb+knee", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(readFloatImage(dir / "out/frame_000001.exr").type(), CV_32FC3);
  EXPECT_FALSE(fs::exists(dir / "out/frame_000001.png"));
  EXPECT_EQ(mp4FrameRate(dir / "out/live.mp4"), 30.0);
  const nlohmann::json stats = test::readJson(dir / "out/stats.json");
  EXPECT_EQ(stats["camera"]["response"], "srgb+knee");
}

}  // namespace
}  // namespace geomr
