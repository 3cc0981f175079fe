// geomr calibrate (docs/design.md section 3, "Edge self-calibration"): the file it writes, the
// sources it refuses, and --calibration FILE reading it back.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "json_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;

using test::readJson;

/// Whether `err` is one line (the error message) naming `expected`.
void expectOneLineError(const test::CliResult& r, const std::string& expected) {
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
}

void expectIntrinsics(const nlohmann::json& k) {
  for (const char* key : {"fx", "fy", "cx", "cy"}) {
    ASSERT_TRUE(k.contains(key)) << k.dump();
    EXPECT_TRUE(k[key].is_number()) << key;
  }
  ASSERT_TRUE(k.contains("distortion")) << k.dump();
  EXPECT_EQ(k["distortion"].size(), 5u);
}

TEST(CalibrateCli, WritesTheCalibrationOfARegisteredSequence) {
  test::TempDir dir;
  const std::string out = dir / "calibration.json";
  const auto r = runCli({"calibrate", "synth://table?frames=4", "--out", out});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_NE(r.err.find("px before"), std::string::npos) << r.err;
  const nlohmann::json j = readJson(out);
  expectIntrinsics(j["depth_intrinsics"]);
  expectIntrinsics(j["color_intrinsics"]);
  ASSERT_EQ(j["depth_to_color"].size(), 4u);
  for (const auto& row : j["depth_to_color"]) EXPECT_EQ(row.size(), 4u);
  EXPECT_DOUBLE_EQ(j["depth_to_color"][3][3].get<double>(), 1.0);
  EXPECT_TRUE(j["alignment_px"]["before"].is_number());
  EXPECT_TRUE(j["alignment_px"]["after"].is_number());
  EXPECT_EQ(j["frames"].get<int>(), 4);
  // The synthetic source is registered (one camera, focal 585 px): the estimate stays there.
  EXPECT_NEAR(j["depth_intrinsics"]["fx"].get<double>(), 585.0, 0.02 * 585.0);
  for (int axis = 0; axis < 3; ++axis) {
    EXPECT_NEAR(j["depth_to_color"][axis][3].get<double>(), 0.0, 0.01) << "metres";
  }
  EXPECT_DOUBLE_EQ(j["color_intrinsics"]["fx"].get<double>(), 585.0);
}

TEST(CalibrateCli, FrameRangeSelectsFrames) {
  test::TempDir dir;
  const auto r =
      runCli({"calibrate", "synth://table?frames=6", "--frames", "2:5", "--out", dir / "c.json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_EQ(readJson(dir / "c.json")["frames"].get<int>(), 3);
}

TEST(CalibrateCli, RefusesTooFewFrames) {
  test::TempDir dir;
  const std::string out = dir / "calibration.json";
  const auto r = runCli({"calibrate", "synth://table?frames=1", "--out", out});
  expectOneLineError(r, "expected at least 2");
  EXPECT_NE(r.err.find("synth://table?frames=1"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_empty(dir.path())) << "no half-written output";
}

TEST(CalibrateCli, RefusesAFlatScene) {
  test::TempDir dir;
  const std::string source = dir / "flat";
  test::copySevenScenes(source, 3);
  const cv::Mat flat(480, 640, CV_16UC1, cv::Scalar(2000));  // a wall 2 m away, millimetres
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(cv::imwrite((fs::path(source) / test::frameName(i, "depth.png")).string(), flat));
  }
  const std::string out = dir / "calibration.json";
  const auto r = runCli({"calibrate", source, "--out", out});
  expectOneLineError(r, "occluding-contour points");
  EXPECT_FALSE(fs::exists(out));
}

// ---- geomr condition's stats.json carries the same measure --------------------------------------

TEST(ConditionEdgeAlignment, StatsHoldPerFrameAndMean) {
  test::TempDir dir;
  const auto r = runCli({"condition", "synth://table?frames=2", "--out", dir / "c"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json e = readJson(dir / "c/stats.json")["edge_alignment_px"];
  ASSERT_EQ(e["per_frame"].size(), 2u) << e.dump();
  double raw = 0.0, mapped = 0.0, refined = 0.0;
  for (const auto& f : e["per_frame"]) {
    raw += f["raw"].get<double>();
    mapped += f["mapped"].get<double>();
    refined += f["refined"].get<double>();  // edge refinement is on by default
  }
  EXPECT_NEAR(e["mean"]["raw"].get<double>(), raw / 2.0, 1e-9);
  EXPECT_NEAR(e["mean"]["mapped"].get<double>(), mapped / 2.0, 1e-9);
  EXPECT_NEAR(e["mean"]["refined"].get<double>(), refined / 2.0, 1e-9);
  // A registered source: mapping with the identity keeps the contours where they are (pixels).
  EXPECT_NEAR(e["mean"]["mapped"].get<double>(), e["mean"]["raw"].get<double>(), 0.5);
}

// ---- --calibration FILE on the commands that take a source ------------------------------------

/// A calibration file as `geomr calibrate` writes it, for 640 x 480 cameras.
std::string calibrationText(double depthFx, double tx) {
  nlohmann::json k = {{"width", 640},
                      {"height", 480},
                      {"fx", 585.0},
                      {"fy", 585.0},
                      {"cx", 320.0},
                      {"cy", 240.0},
                      {"distortion", {0, 0, 0, 0, 0}}};
  nlohmann::json d = k;
  d["fx"] = depthFx;
  d["fy"] = depthFx;
  return nlohmann::json{
      {"depth_intrinsics", d},
      {"color_intrinsics", k},
      {"depth_to_color", {{1, 0, 0, tx}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}},
      {"alignment_px", {{"before", 10.0}, {"after", 5.0}}},
      {"frames", 2}}
      .dump();
}

TEST(CalibrationOption, SetsTheSourcesCamerasAndExplicitFlagsOverrideIt) {
  test::TempDir dir;
  const std::string file = dir / "calibration.json";
  test::writeText(file, calibrationText(640.0, 0.025));
  const auto r = runCli({"info", "synth://table?frames=1", "--calibration", file, "--json"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_DOUBLE_EQ(j["depth"]["fx"].get<double>(), 640.0);
  EXPECT_DOUBLE_EQ(j["color"]["fx"].get<double>(), 585.0);
  EXPECT_DOUBLE_EQ(j["depth_to_color"][0][3].get<double>(), 0.025);
  // --depth-intrinsics wins over the file's depth intrinsics.
  const std::string k = dir / "k.txt";
  test::writeText(k, "600 0 320\n0 600 240\n0 0 1\n");
  const auto o = runCli(
      {"info", "synth://table?frames=1", "--calibration", file, "--depth-intrinsics", k, "--json"});
  ASSERT_EQ(o.exitCode, 0) << o.err;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(o.out)["depth"]["fx"].get<double>(), 600.0);
}

TEST(CalibrationOption, BadFilesAreRefusedNamingTheFile) {
  test::TempDir dir;
  const std::string notJson = dir / "broken.json";
  test::writeText(notJson, "{\"depth_intrinsics\": ");
  expectOneLineError(runCli({"info", "synth://table?frames=1", "--calibration", notJson, "--json"}),
                     notJson);
  const std::string noTransform = dir / "short.json";
  nlohmann::json j = nlohmann::json::parse(calibrationText(640.0, 0.0));
  j["depth_to_color"] = {{1, 0, 0}, {0, 1, 0}};
  test::writeText(noTransform, j.dump());
  expectOneLineError(
      runCli({"info", "synth://table?frames=1", "--calibration", noTransform, "--json"}),
      "depth_to_color");
  const std::string wrongSize = dir / "size.json";
  j = nlohmann::json::parse(calibrationText(640.0, 0.0));
  j["depth_intrinsics"]["width"] = 320;
  test::writeText(wrongSize, j.dump());
  expectOneLineError(
      runCli({"info", "synth://table?frames=1", "--calibration", wrongSize, "--json"}),
      "depth_intrinsics.width");
  expectOneLineError(
      runCli({"info", "synth://table?frames=1", "--calibration", dir / "missing.json"}),
      "missing.json");
}

}  // namespace
}  // namespace geomr
