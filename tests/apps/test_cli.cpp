// The geomr binary end to end: exit codes, one-line errors, `info --json` on every bundled source.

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
using test::dataPath;
using test::runCli;
using ::testing::HasSubstr;
using ::testing::StartsWith;

nlohmann::json infoJson(const std::string& source, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> args = {"info", source, "--json"};
  args.insert(args.end(), extra.begin(), extra.end());
  const auto r = runCli(args);
  EXPECT_EQ(r.exitCode, 0) << r.err;
  return nlohmann::json::parse(r.out);
}

void expectCamera(const nlohmann::json& k, int width, int height, double fx) {
  ASSERT_TRUE(k.is_object());
  EXPECT_EQ(k["width"], width);
  EXPECT_EQ(k["height"], height);
  EXPECT_NEAR(k["fx"].get<double>(), fx, 0.5);
  for (const char* key : {"fy", "cx", "cy"}) EXPECT_TRUE(k[key].is_number()) << key;
}

TEST(CliInfo, SevenScenesJson) {
  const auto j = infoJson(dataPath("rgbd/7scenes-redkitchen"));
  EXPECT_EQ(j["format"], "7scenes");
  EXPECT_EQ(j["frames"], 16);
  expectCamera(j["color"], 640, 480, 585.0);
  expectCamera(j["depth"], 640, 480, 585.0);
  EXPECT_EQ(j["depth_scale"], 1000.0);
  EXPECT_EQ(j["has_poses"], true);
  EXPECT_EQ(j["frames_read"], 16);
  // Kinect v1 in a kitchen: most pixels measured, not all.
  EXPECT_GT(j["valid_depth_fraction"].get<double>(), 0.5);
  EXPECT_LT(j["valid_depth_fraction"].get<double>(), 1.0);
}

TEST(CliInfo, MaxFramesBoundsTheScan) {
  const auto j = infoJson(dataPath("rgbd/7scenes-redkitchen"), {"--max-frames", "3"});
  EXPECT_EQ(j["frames"], 16);
  EXPECT_EQ(j["frames_read"], 3);
}

TEST(CliInfo, EveryBundledSource) {
  struct Expected {
    const char* path;
    const char* format;
    int frames;
    double fx;
    double depthScale;
    bool poses;
  };
  const Expected cases[] = {
      {"rgbd/oni/kinect-v1-12frames.oni", "oni", 12, 576.0, 1000.0, false},
      {"rgbd/single/tum", "tum-frame", 1, 525.0, 5000.0, false},
      {"rgbd/single/nyu", "nyu-frame", 1, 518.8579, 0.0, false},
      {"rgbd/single/sun", "sun-frame", 1, 525.0, 1000.0, false},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.path);
    const auto j = infoJson(dataPath(c.path));
    EXPECT_EQ(j["format"], c.format);
    EXPECT_EQ(j["frames"], c.frames);
    EXPECT_NEAR(j["color"]["fx"].get<double>(), c.fx, 1.0);
    EXPECT_TRUE(j["depth"].is_object());
    EXPECT_EQ(j["depth_scale"].get<double>(), c.depthScale);
    EXPECT_EQ(j["has_poses"], c.poses);
    EXPECT_GT(j["valid_depth_fraction"].get<double>(), 0.3);
  }
}

TEST(CliInfo, ColourOnlySourceHasNullDepth) {
  test::TempDir dir;
  test::copySevenScenes(dir.path().string(), 2);
  for (int i = 0; i < 2; ++i) fs::remove(dir / test::frameName(i, "depth.png"));
  const auto j = infoJson(dir.path().string());
  EXPECT_EQ(j["format"], "color-only");
  EXPECT_TRUE(j["depth"].is_null());
  EXPECT_TRUE(j["valid_depth_fraction"].is_null());
}

TEST(CliInfo, TextOutput) {
  const auto r = runCli({"info", dataPath("rgbd/single/tum")});
  EXPECT_EQ(r.exitCode, 0);
  EXPECT_THAT(r.out, HasSubstr("format:       tum-frame"));
  EXPECT_THAT(r.out, HasSubstr("depth scale:  5000"));
}

TEST(CliErrors, MissingSourceIsOneLineError) {
  const auto r = runCli({"info", "/nonexistent/seq", "--json"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_TRUE(r.out.empty());
  EXPECT_THAT(r.err, StartsWith("geomr: error: source '/nonexistent/seq' does not exist"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(CliErrors, BadFrameStopsUnlessSkipped) {
  test::TempDir dir;
  test::copySevenScenes(dir.path().string(), 3);
  test::copyBytes(test::sevenScenesDir() + "/" + test::frameName(1, "color.jpg"),
                  dir / test::frameName(1, "color.jpg"), 1000);
  const auto stop = runCli({"info", dir.path().string(), "--json"});
  EXPECT_EQ(stop.exitCode, 1);
  EXPECT_THAT(stop.err, HasSubstr("frame 1"));
  const auto skip = runCli({"info", dir.path().string(), "--json", "--skip-bad-frames"});
  ASSERT_EQ(skip.exitCode, 0) << skip.err;
  const auto j = nlohmann::json::parse(skip.out);
  EXPECT_EQ(j["frames_read"], 2);
  EXPECT_EQ(j["frames_skipped"], 1);
  EXPECT_THAT(skip.err, HasSubstr("warning: skipped frame 1"));
}

TEST(CliErrors, UsageErrors) {
  EXPECT_NE(runCli({}).exitCode, 0);
  EXPECT_NE(runCli({"frobnicate"}).exitCode, 0);
  EXPECT_NE(runCli({"info"}).exitCode, 0);  // SOURCE is required
  EXPECT_NE(runCli({"info", dataPath("rgbd/single/tum"), "--depth-scale", "abc"}).exitCode, 0);
}

TEST(CliHelp, EverySubcommandHasHelp) {
  for (const char* cmd : {"info", "condition", "demo"}) {
    const auto r = runCli({cmd, "--help"});
    EXPECT_EQ(r.exitCode, 0) << cmd;
    EXPECT_THAT(r.out, HasSubstr("Usage")) << cmd;
  }
  const auto top = runCli({"--help"});
  EXPECT_EQ(top.exitCode, 0);
  EXPECT_THAT(top.out, HasSubstr("info"));
  EXPECT_THAT(top.out, HasSubstr("demo"));
}

TEST(CliDemo, WritesContactSheetAndSourceReport) {
  test::TempDir dir;
  const auto r = runCli({"demo", "--out", dir / "out"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat sheet = cv::imread(dir / "out/contact_sheet.png");
  ASSERT_FALSE(sheet.empty());
  EXPECT_GT(sheet.cols, 1000);
  std::ifstream in(dir / "out/sources.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_EQ(j.size(), 5u);
  EXPECT_EQ(j[0]["format"], "7scenes");
  EXPECT_EQ(j[1]["frames_read"], 12);
  // No temporary files left behind.
  for (const auto& e : fs::directory_iterator(dir / "out")) {
    EXPECT_THAT(e.path().filename().string(), ::testing::Not(StartsWith(".")));
  }
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

TEST(CliCondition, WritesFramesOfTheHalfOpenRange) {
  test::TempDir dir;
  const auto r =
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "c", "--frames", "2:4"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  for (const char* stem : {"depth", "valid", "color"}) {
    EXPECT_TRUE(fs::exists(dir / ("c/" + std::string(stem) + "_000002.png"))) << stem;
    EXPECT_TRUE(fs::exists(dir / ("c/" + std::string(stem) + "_000003.png"))) << stem;
    EXPECT_FALSE(fs::exists(dir / ("c/" + std::string(stem) + "_000004.png"))) << stem;
    EXPECT_FALSE(fs::exists(dir / ("c/" + std::string(stem) + "_000001.png"))) << stem;
  }
  const cv::Mat depth = cv::imread(dir / "c/depth_000002.png", cv::IMREAD_UNCHANGED);
  const cv::Mat valid = cv::imread(dir / "c/valid_000002.png", cv::IMREAD_UNCHANGED);
  const cv::Mat raw = cv::imread(test::sevenScenesDir() + "/" + test::frameName(2, "depth.png"),
                                 cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  ASSERT_EQ(valid.type(), CV_8UC1);
  // Measured pixels stay within a few cm of the raw millimetres after smoothing.
  cv::Mat diff;
  cv::absdiff(depth, raw, diff);
  EXPECT_LT(cv::mean(diff, valid == 255)[0], 10.0) << "mm";
  EXPECT_EQ(cv::countNonZero(depth == 0), cv::countNonZero(valid == 0));
  std::ifstream in(dir / "c/intrinsics.json");
  const auto k = nlohmann::json::parse(in);
  EXPECT_EQ(k["width"], 640);
  EXPECT_EQ(k["fx"], 585.0);
}

TEST(CliCondition, ConfigErrorsNameTheKey) {
  test::TempDir dir;
  test::writeText(dir / "c.json", R"({"filter": {"radius": 4, "sigma": 2}})");
  const auto r = runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config",
                         dir / "c.json", "--frames", "0:1"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_THAT(r.err, HasSubstr("filter: unknown key 'sigma'"));
  test::writeText(dir / "c.json", R"({"filter": {"radius": "big"}})");
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.json"})
          .err,
      HasSubstr("filter.radius: wrong type"));
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--frames", "5:2"}).err,
      HasSubstr("end before start"));
}

}  // namespace
}  // namespace geomr
