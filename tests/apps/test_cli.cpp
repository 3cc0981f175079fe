// The geomr binary end to end: exit codes, one-line errors, `info --json` on every bundled source.

#include <algorithm>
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
  // A single frame defines the world: it has the identity pose (docs/design.md section 2).
  const Expected cases[] = {
      {"rgbd/oni/kinect-v1-12frames.oni", "oni", 12, 576.0, 1000.0, false},
      {"rgbd/single/tum", "tum-frame", 1, 525.0, 5000.0, true},
      {"rgbd/single/nyu", "nyu-frame", 1, 518.8579, 0.0, true},
      {"rgbd/single/sun", "sun-frame", 1, 525.0, 1000.0, true},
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

TEST(CliInfo, SyntheticSource) {
  const auto j = infoJson("synth://table?frames=3");
  EXPECT_EQ(j["format"], "synth");
  EXPECT_EQ(j["location"], "synth://table?frames=3");
  EXPECT_EQ(j["frames"], 3);
  EXPECT_EQ(j["frames_read"], 3);
  expectCamera(j["color"], 640, 480, 585.0);
  expectCamera(j["depth"], 640, 480, 585.0);
  EXPECT_EQ(j["has_poses"], true);
  // The table scene fills the view; the Kinect noise model drops grazing and edge pixels.
  EXPECT_GT(j["valid_depth_fraction"].get<double>(), 0.5);
  EXPECT_LT(j["valid_depth_fraction"].get<double>(), 1.0);

  const auto bad = runCli({"info", "synth://table?frames=3&fps=30"});
  EXPECT_EQ(bad.exitCode, 1);
  EXPECT_THAT(bad.err, StartsWith("geomr: error: source 'synth://table?frames=3&fps=30': "));
  EXPECT_THAT(bad.err, HasSubstr("'fps'"));
  EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
}

TEST(CliSynthSource, ConditionAndNormalsEvalReadIt) {
  test::TempDir dir;
  const std::string spec = "synth://table?frames=2&width=320&height=240&seed=3";
  auto r = runCli({"condition", spec, "--out", dir / "c"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "c/depth_000001.png"));
  EXPECT_TRUE(fs::exists(dir / "c/normals_000001.exr"));
  // The source's own ground truth is the reference, as for a `geomr synth` folder.
  r = runCli({"normals-eval", spec, "--out", dir / "e", "--methods", "raw,gif"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / "e/report.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"], 2);
  EXPECT_EQ(j["ground_truth"], true);
  EXPECT_EQ(j["poses"], true);
  EXPECT_GT(j["methods"]["gif"]["structure"]["pixels"].get<std::size_t>(), 1000u);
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
  EXPECT_EQ(runCli({}).exitCode, 2);
  EXPECT_EQ(runCli({"frobnicate"}).exitCode, 2);
  EXPECT_EQ(runCli({"info"}).exitCode, 2);  // SOURCE is required
  EXPECT_EQ(runCli({"info", dataPath("rgbd/single/tum"), "--depth-scale", "abc"}).exitCode, 2);
}

TEST(CliHelp, EverySubcommandHasHelp) {
  for (const char* cmd : {"info", "condition", "demo", "synth", "normals-eval"}) {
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
  EXPECT_THAT(r.err, HasSubstr("c.json:1: conditioning.filter: unknown key 'sigma'"));
  test::writeText(dir / "c.json", R"({"filter": {"radius": "big"}})");
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.json"})
          .err,
      HasSubstr("c.json:1: conditioning.filter.radius: expected an integer"));
  // JSON writers put integers as 8.0: an integral number is an integer, 8.5 is not.
  test::writeText(dir / "c.json", R"({"filter": {"radius": 8.0}})");
  EXPECT_EQ(runCli({"condition", test::sevenScenesDir(), "--out", dir / "o8", "--config",
                    dir / "c.json", "--frames", "0:1"})
                .exitCode,
            0);
  test::writeText(dir / "c.json", R"({"filter": {"radius": 8.5}})");
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.json"})
          .err,
      HasSubstr("c.json:1: conditioning.filter.radius: expected an integer"));
  // YAML config files: the same reader, with the line of the offending key.
  test::writeText(dir / "c.yaml", "filter:\n  radius: 4\n  sigma: 2\n");
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.yaml"})
          .err,
      HasSubstr("c.yaml:3: conditioning.filter: unknown key 'sigma'"));
  test::writeText(dir / "c.yaml", "holes: {radius: 0}\n");
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.yaml"})
          .err,
      HasSubstr("c.yaml:1: conditioning.holes: "));
  EXPECT_THAT(
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "o", "--frames", "5:2"}).err,
      HasSubstr("end before start"));
}

TEST(CliCondition, ConfigKeysThatAreNotNamesAreInputErrors) {
  // Found by fuzz/fuzz_condition_config: YAML allows a mapping, a list or nothing as a key, and
  // the check for unknown keys converted every key to a string, so yaml-cpp's BadConversion
  // escaped as an internal error. The first file is the fuzzer's input, a JSON config with ':'
  // appended (the whole mapping became a key).
  test::TempDir dir;
  const std::string fuzzed =
      R"({"map_=to_color": false, "holes": {"enabled": false}, "filter": {"radius": 4, "eps": )"
      R"(0.001, "guide": "color"}, "crop": {"coverage": 0.9}}:)"
      "\n";
  for (const std::string& config :
       {fuzzed, std::string("[1, 2]: 3\n"), std::string("filter:\n  ~: 4\n")}) {
    test::writeText(dir / "c.yaml", config);
    const auto r = runCli(
        {"condition", test::sevenScenesDir(), "--out", dir / "o", "--config", dir / "c.yaml"});
    EXPECT_EQ(r.exitCode, 1) << config;
    EXPECT_THAT(r.err, HasSubstr(dir / "c.yaml")) << config;
    EXPECT_THAT(r.err, HasSubstr(": a key must be a name, not a list, a mapping or empty"))
        << config;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST(CliCondition, ConfigIsReadAlikeFromJsonAndYaml) {
  // With every stage switched off, conditioning is the identity: the written depth is the raw
  // 7-Scenes depth, millimetre for millimetre (the uint16 mm -> metres -> mm round trip is exact).
  test::TempDir dir;
  test::writeText(dir / "off.json", R"({"map_to_color": false, "crop": {"enabled": false},
  "refine": {"enabled": false}, "holes": {"enabled": false}, "filter": {"enabled": false}})");
  test::writeText(dir / "off.yaml", R"(map_to_color: false
crop: {enabled: false}
refine: {enabled: false}
holes:
  enabled: false
filter:
  enabled: false
)");
  for (const char* config : {"off.json", "off.yaml"}) {
    const auto r = runCli({"condition", test::sevenScenesDir(), "--out", dir / config + "-out",
                           "--frames", "0:1", "--config", dir / config});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  const auto r =
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "default", "--frames", "0:1"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat raw = cv::imread(test::sevenScenesDir() + "/" + test::frameName(0, "depth.png"),
                                 cv::IMREAD_UNCHANGED);
  const cv::Mat fromJson = cv::imread(dir / "off.json-out/depth_000000.png", cv::IMREAD_UNCHANGED);
  const cv::Mat fromYaml = cv::imread(dir / "off.yaml-out/depth_000000.png", cv::IMREAD_UNCHANGED);
  const cv::Mat conditioned = cv::imread(dir / "default/depth_000000.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(fromJson.type(), CV_16UC1);
  ASSERT_EQ(fromJson.size(), raw.size());
  ASSERT_EQ(fromYaml.size(), raw.size());
  EXPECT_EQ(cv::countNonZero(fromJson != raw), 0);
  EXPECT_EQ(cv::countNonZero(fromYaml != raw), 0);
  // The defaults do condition: holes filled and depth smoothed.
  ASSERT_EQ(conditioned.size(), raw.size());
  EXPECT_GT(cv::countNonZero(conditioned != raw), 10000);
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

void expectStats(const nlohmann::json& s, const std::string& what) {
  ASSERT_TRUE(s.is_object()) << what;
  for (const char* key : {"mean_deg", "median_deg", "rms_deg", "p95_deg", "within_5deg"}) {
    ASSERT_TRUE(s.contains(key)) << what << " " << key;
    if (s["pixels"].get<std::size_t>() == 0) {
      EXPECT_TRUE(s[key].is_null()) << what << " " << key;
    } else {
      ASSERT_TRUE(s[key].is_number()) << what << " " << key;  // JSON has no NaN: never a string
    }
  }
  ASSERT_TRUE(s["pixels"].is_number_unsigned()) << what;
  if (s["pixels"].get<std::size_t>() > 0) {
    EXPECT_GE(s["within_5deg"].get<double>(), 0.0);
    EXPECT_LE(s["within_5deg"].get<double>(), 1.0);
    EXPECT_LE(s["median_deg"].get<double>(), s["p95_deg"].get<double>() + 1e-9) << what;
    EXPECT_LE(s["mean_deg"].get<double>(), s["rms_deg"].get<double>() + 1e-9) << what;
  }
}

TEST(CliNormalsEval, SyntheticSequenceReportHasTheSchemaAndPictures) {
  test::TempDir dir;
  auto r = runCli({"synth", "--out", dir / "s", "--frames", "3", "--width", "320", "--height",
                   "240", "--focal", "292.5", "--seed", "4"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "s/normals_000002.exr"));
  EXPECT_TRUE(fs::exists(dir / "s/planes_000002.png"));
  EXPECT_TRUE(fs::exists(dir / "s/frame-000002.pose.txt"));
  // Same seed, same bytes: deterministic.
  r = runCli({"synth", "--out", dir / "t", "--frames", "3", "--width", "320", "--height", "240",
              "--focal", "292.5", "--seed", "4"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat a = cv::imread(dir / "s/frame-000001.depth.png", cv::IMREAD_UNCHANGED);
  const cv::Mat b = cv::imread(dir / "t/frame-000001.depth.png", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);

  r = runCli({"normals-eval", dir / "s", "--out", dir / "e", "--heatmap-every", "2"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / "e/report.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["frames"], 3);
  EXPECT_EQ(j["ground_truth"], true);
  const std::vector<std::string> methods = {
      "raw",          "gif",         "blended",   "blended_rnm", "pcl_covariance",
      "pcl_gradient", "opencv_fals", "opencv_sri"};
  ASSERT_EQ(j["methods"].size(), methods.size());
  for (const std::string& m : methods) {
    const auto& e = j["methods"][m];
    expectStats(e["plane"], m + ".plane");
    expectStats(e["structure"], m + ".structure");
    EXPECT_GT(e["plane"]["pixels"].get<std::size_t>(), 10000u) << m;
    EXPECT_TRUE(e["temporal_deg"].is_number()) << m;
    EXPECT_GT(e["ms_per_frame"].get<double>(), 0.0) << m;
    EXPECT_TRUE(fs::exists(dir / ("e/heatmap_" + m + "_000000.png"))) << m;
    EXPECT_TRUE(fs::exists(dir / ("e/heatmap_" + m + "_000002.png"))) << m;
    EXPECT_FALSE(fs::exists(dir / ("e/heatmap_" + m + "_000001.png"))) << m;
    EXPECT_TRUE(fs::exists(dir / ("e/histogram_" + m + ".png"))) << m;
  }
  // Blending reduces the plane error of the guided-filtered normals.
  EXPECT_LT(j["methods"]["blended"]["plane"]["median_deg"].get<double>(),
            j["methods"]["gif"]["plane"]["median_deg"].get<double>());
  std::ifstream csv(dir / "e/report.csv");
  std::string line;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 1 + 2 * 8);  // header + plane and structure per method
  std::ifstream html(dir / "e/index.html");
  const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_THAT(page, HasSubstr("heatmap_blended_000002.png"));
  EXPECT_THAT(page, HasSubstr("histogram_opencv_sri.png"));
}

TEST(CliNormalsEval, RealDataWithoutPlanesOrDepthGivesClearAnswers) {
  test::TempDir dir;
  // Real frames: the plane reference comes from fits on raw points; no structure category.
  auto r = runCli({"normals-eval", test::sevenScenesDir(), "--out", dir / "e", "--frames", "0:2",
                   "--methods", "gif,blended"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / "e/report.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["ground_truth"], false);
  EXPECT_TRUE(j["methods"]["gif"]["structure"].is_null());
  expectStats(j["methods"]["blended"]["plane"], "blended.plane");
  EXPECT_GT(j["methods"]["blended"]["plane"]["pixels"].get<std::size_t>(), 10000u);

  // All-invalid depth: the frames are evaluated, no planes are found, the report says so.
  test::copySevenScenes(dir / "z", 2);
  for (int i = 0; i < 2; ++i) {
    const std::string depth = dir / ("z/" + test::frameName(i, "depth.png"));
    cv::imwrite(depth, cv::Mat(480, 640, CV_16UC1, cv::Scalar(0)));
  }
  r = runCli({"normals-eval", dir / "z", "--out", dir / "ez"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("no plane pixels"));
  std::ifstream inz(dir / "ez/report.json");
  const auto jz = nlohmann::json::parse(inz);
  for (const auto& [name, m] : jz["methods"].items()) {
    expectStats(m["plane"], name);
    EXPECT_EQ(m["plane"]["pixels"], 0) << name;
  }

  r = runCli({"normals-eval", test::sevenScenesDir(), "--out", dir / "x", "--methods", "sobel"});
  EXPECT_EQ(r.exitCode, 1);
  EXPECT_THAT(r.err, HasSubstr("unknown normal method 'sobel'"));
}

TEST(CliCondition, WritesBlendedNormalsAndPlanes) {
  test::TempDir dir;
  const auto r =
      runCli({"condition", test::sevenScenesDir(), "--out", dir / "c", "--frames", "0:1"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 1);
  cv::Mat bgr = cv::imread(dir / "c/normals_000000.exr", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(bgr.type(), CV_32FC3);
  const cv::Mat depth = cv::imread(dir / "c/depth_000000.png", cv::IMREAD_UNCHANGED);
  int unit = 0, valid = 0;
  for (int v = 0; v < bgr.rows; v += 4) {
    for (int u = 0; u < bgr.cols; u += 4) {
      const cv::Vec3f n = bgr.at<cv::Vec3f>(v, u);  // B, G, R = z, y, x
      if (n.dot(n) == 0.0f) continue;
      ++valid;
      if (std::abs(std::sqrt(n.dot(n)) - 1.0f) < 1e-4f && n[0] < 0.0f) ++unit;  // z < 0: faces us
    }
  }
  EXPECT_GT(valid, 10000);
  EXPECT_GT(unit, 0.95 * valid);
  std::ifstream in(dir / "c/planes_000000.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_GE(j["planes"].size(), 1u);
  const auto& p = j["planes"][0];
  double len = 0;
  for (double c : p["normal"]) len += c * c;
  EXPECT_NEAR(len, 1.0, 1e-9);
  EXPECT_GT(p["offset"].get<double>(), 0.0);
  EXPECT_GT(p["inliers"].get<int>(), 1000);
}

// Issue 20 A.5: `ibl prefilter --levels 100` shifted an int by 99. Every numeric ibl option is a
// usage error (exit 2) out of its range, named with the range, before any file is read or written.
TEST(CliIbl, NumericOptionsOutOfRangeAreUsageErrors) {
  test::TempDir dir;
  const std::string pano = dataPath("panoramas/st_fagans_interior_512.hdr");
  const std::string out = (dir.path() / "probe").string();
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"prefilter", pano, "--out", out, "--levels", "100"}, "--levels"},
      {{"prefilter", pano, "--out", out, "--levels", "1"}, "--levels"},
      {{"prefilter", pano, "--out", out, "--size", "32", "--levels", "7"}, "log2(size) + 1 = 6"},
      {{"prefilter", pano, "--out", out, "--size", "100"}, "power of two"},
      {{"prefilter", pano, "--out", out, "--size", "4096"}, "--size"},
      {{"prefilter", pano, "--out", out, "--samples", "0"}, "--samples"},
      {{"prefilter", pano, "--out", out, "--irradiance-size", "100000"}, "--irradiance-size"},
      {{"prefilter", pano, "--out", out, "--diffuse-samples", "-1"}, "--diffuse-samples"},
      {{"dfg", "--out", (dir.path() / "d.exr").string(), "--size", "100000"}, "--size"},
      {{"dfg", "--out", (dir.path() / "d.exr").string(), "--samples", "2000000000"}, "--samples"},
  };
  for (const auto& [args, needle] : cases) {
    std::vector<std::string> full = {"ibl"};
    full.insert(full.end(), args.begin(), args.end());
    const auto r = runCli(full);
    EXPECT_EQ(r.exitCode, 2) << needle << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(needle));
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir.path() / "d.exr"));
  // --help gives the ranges.
  const auto help = runCli({"ibl", "prefilter", "--help"});
  EXPECT_EQ(help.exitCode, 0);
  EXPECT_THAT(help.out, HasSubstr("2 to log2(--size) + 1"));
  EXPECT_THAT(help.out, HasSubstr("2 to 2048"));
}

}  // namespace
}  // namespace geomr
