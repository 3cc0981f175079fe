// `geomr live` end to end (issue 15, items 1, 4 and 5 without the window): the bundled Kinect v1
// recording played losslessly and in real time, the frame-budget stats.json, dropped-frame
// accounting under an artificially slow stage, SIGINT and SIGTERM ending a session with a
// finalised video, truncated recordings, bad frames, and the missing window.
//
// The recording's frame count (12) is its own: `geomr info` and the OpenNI2 player agree on it.
// The video's frame count is read from its MP4 sample table (the test links no video decoder):
// a finalised MP4 has a `moov` box whose `stsz` box counts the frames, a video cut short by a
// killed writer has none.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "json_support.hpp"
#include "mp4_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using test::runCli;
using ::testing::HasSubstr;

constexpr std::size_t kRecordingFrames = 12;

std::string recording() { return test::dataPath("rgbd/oni/kinect-v1-12frames.oni"); }

using test::mp4FrameCount;
using test::readJson;

/// Files of `dir` whose name contains "partial" (temporary outputs left behind).
std::vector<std::string> partialFiles(const std::string& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().find("partial") != std::string::npos) {
      found.push_back(e.path().string());
    }
  }
  return found;
}

/// Every stats.json key of issue 15 is there; every stage that ran has p50 <= p95 <= max.
void expectStatsShape(const json& s) {
  for (const char* key :
       {"frames", "dropped", "warmup_frames", "stages", "geometry_ms", "latency_ms"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  ASSERT_TRUE(s["stages"].is_object());
  EXPECT_EQ(s["stages"].size(), 7u);
  const auto ordered = [](const json& p, const std::string& what) {
    if (p.is_null()) return;
    ASSERT_TRUE(p.is_object()) << what;
    EXPECT_LE(p["p50"].get<double>(), p["p95"].get<double>()) << what;
    EXPECT_LE(p["p95"].get<double>(), p["max"].get<double>()) << what;
    EXPECT_GE(p["p50"].get<double>(), 0.0) << what;
  };
  for (const char* stage : {"conditioning", "normals", "tracking", "fusion", "light_estimation",
                            "environment", "render"}) {
    ASSERT_TRUE(s["stages"].contains(stage)) << stage;
    ordered(s["stages"][stage], stage);
  }
  ordered(s["geometry_ms"], "geometry_ms");
  ordered(s["latency_ms"], "latency_ms");
  EXPECT_TRUE(s.contains("geomr_version"));
}

/// Per frame, geometry_ms is the sum of four stages, so each of its order statistics is at
/// least that of each stage, and its maximum at most the sum of theirs.
void expectGeometryIsTheSumOfItsStages(const json& s) {
  double maxSum = 0.0;
  for (const char* stage : {"conditioning", "normals", "tracking", "fusion"}) {
    const json& p = s["stages"][stage];
    if (p.is_null()) continue;
    EXPECT_GE(s["geometry_ms"]["p50"].get<double>(), p["p50"].get<double>()) << stage;
    EXPECT_GE(s["geometry_ms"]["max"].get<double>(), p["max"].get<double>()) << stage;
    maxSum += p["max"].get<double>();
  }
  EXPECT_LE(s["geometry_ms"]["max"].get<double>(), maxSum * (1 + 1e-9));
}

TEST(CliLive, RecordingPlaysLosslesslyWithTrackingAndAFinalisedVideo) {
  test::TempDir dir;
  const auto r = runCli({"live", recording(), "--no-window", "--out", dir / "out", "--frames-out"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const json s = readJson(dir / "out/stats.json");
  expectStatsShape(s);
  EXPECT_EQ(s["frames"], kRecordingFrames);
  EXPECT_EQ(s["dropped"], 0);
  EXPECT_EQ(s["skipped_frames"], 0);
  EXPECT_EQ(s["warmup_frames"], 10);
  EXPECT_EQ(s["interrupted"], false);
  // The recording has no poses: tracking and fusion ran; no estimated light or environment.
  for (const char* stage : {"conditioning", "normals", "tracking", "fusion", "render"}) {
    EXPECT_TRUE(s["stages"][stage].is_object()) << stage;
  }
  EXPECT_TRUE(s["stages"]["light_estimation"].is_null());
  EXPECT_TRUE(s["stages"]["environment"].is_null());
  expectGeometryIsTheSumOfItsStages(s);
  EXPECT_EQ(mp4FrameCount(dir / "out/live.mp4"), kRecordingFrames);
  EXPECT_TRUE(fs::exists(dir / "out/frame_000011.png"));
  EXPECT_THAT(partialFiles(dir / "out"), ::testing::IsEmpty());
}

TEST(CliLive, RealtimeAccountsForEveryFrameOfTheRecording) {
  // Paced at 30 fps, a frame not taken before the next arrives is dropped; the video repeats the
  // last composite for it, so it spans the recording from the first frame processed (frame 0
  // unless the loop was descheduled for a frame time at the start) to the last (always taken).
  test::TempDir dir;
  const auto r = runCli({"live", recording(), "--no-window", "--realtime", "--out", dir / "out"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const json s = readJson(dir / "out/stats.json");
  expectStatsShape(s);
  const auto frames = s["frames"].get<std::size_t>();
  EXPECT_GE(frames, 1u);
  EXPECT_EQ(frames + s["dropped"].get<std::size_t>(), kRecordingFrames);
  const std::optional<std::uint32_t> videoFrames = mp4FrameCount(dir / "out/live.mp4");
  ASSERT_TRUE(videoFrames) << "live.mp4 is not a finalised MP4";
  EXPECT_GE(*videoFrames, frames);
  EXPECT_LE(*videoFrames, kRecordingFrames);
}

TEST(CliLive, SlowStageUnderRealtimeDropsFramesAndCountsThem) {
  // 150 ms per frame against 33 ms between frames: most frames are dropped, none is queued.
  test::TempDir dir;
  const auto r = runCli({"live", recording(), "--no-window", "--no-render", "--realtime",
                         "--debug-stage-delay-ms", "150", "--out", dir / "out"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const json s = readJson(dir / "out/stats.json");
  expectStatsShape(s);
  EXPECT_GT(s["dropped"].get<std::size_t>(), 0u);
  EXPECT_EQ(s["frames"].get<std::size_t>() + s["dropped"].get<std::size_t>(), kRecordingFrames);
  EXPECT_TRUE(s["stages"]["render"].is_null());  // --no-render
  EXPECT_FALSE(fs::exists(dir / "out/live.mp4"));
  // Without --realtime the same slow stage loses nothing.
  const auto lossless = runCli({"live", recording(), "--no-window", "--no-render",
                                "--debug-stage-delay-ms", "150", "--out", dir / "lossless"});
  ASSERT_EQ(lossless.exitCode, 0) << lossless.err;
  const json l = readJson(dir / "lossless/stats.json");
  EXPECT_EQ(l["frames"], kRecordingFrames);
  EXPECT_EQ(l["dropped"], 0);
}

/// The geomr binary beside this test's build folder (build/apps/geomr for build/tests/...).
std::string geomrBinary() {
  const fs::path exe = fs::read_symlink("/proc/self/exe");
  return (exe.parent_path().parent_path() / "apps" / "geomr").string();
}

struct Interrupted {
  int status = -1;
  std::string err;
};

/// Runs geomr with `args`, sends `signal` once its first progress line appeared on stderr, and
/// waits for it.
Interrupted runAndSignal(const std::vector<std::string>& args, int signal) {
  int pipeFds[2];
  EXPECT_EQ(::pipe(pipeFds), 0);
  const std::string binary = geomrBinary();
  std::vector<char*> argv{const_cast<char*>(binary.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(pipeFds[1], STDERR_FILENO);
    ::close(pipeFds[0]);
    ::close(pipeFds[1]);
    const int devNull = ::open("/dev/null", O_RDWR);
    ::dup2(devNull, STDIN_FILENO);
    ::dup2(devNull, STDOUT_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(pipeFds[1]);
  Interrupted result;
  bool signalled = false;
  char buffer[4096];
  for (ssize_t n; (n = ::read(pipeFds[0], buffer, sizeof buffer)) > 0;) {
    result.err.append(buffer, static_cast<std::size_t>(n));
    if (!signalled && result.err.find("live: ") != std::string::npos) {
      ::kill(pid, signal);
      signalled = true;
    }
  }
  ::close(pipeFds[0]);
  ::waitpid(pid, &result.status, 0);
  EXPECT_TRUE(signalled) << "no progress line: " << result.err;
  return result;
}

TEST(CliLive, SignalsEndTheSessionWithAPlayableVideoAndStats) {
  ASSERT_TRUE(fs::exists(geomrBinary())) << geomrBinary();
  for (const int signal : {SIGINT, SIGTERM}) {
    SCOPED_TRACE(signal == SIGINT ? "SIGINT" : "SIGTERM");
    test::TempDir dir;
    // 5000 small synthetic frames: the progress line (every 30 frames) comes long before the end.
    const Interrupted r = runAndSignal({"live", "synth://table?frames=5000&width=160&height=120",
                                        "--no-window", "--out", dir / "out"},
                                       signal);
    ASSERT_TRUE(WIFEXITED(r.status)) << r.err;
    EXPECT_EQ(WEXITSTATUS(r.status), 128 + signal) << r.err;
    EXPECT_THAT(r.err, HasSubstr(signal == SIGINT ? "interrupted by SIGINT" : "by SIGTERM"));
    const json s = readJson(dir / "out/stats.json");
    expectStatsShape(s);
    EXPECT_EQ(s["interrupted"], true);
    const auto frames = s["frames"].get<std::size_t>();
    EXPECT_GE(frames, 30u);
    EXPECT_LT(frames, 5000u);
    const std::optional<std::uint32_t> videoFrames = mp4FrameCount(dir / "out/live.mp4");
    ASSERT_TRUE(videoFrames) << "live.mp4 is not a finalised MP4";
    EXPECT_EQ(*videoFrames, frames);  // lossless: one composite per frame
    EXPECT_THAT(partialFiles(dir / "out"), ::testing::IsEmpty());
  }
}

TEST(CliLive, TruncatedRecordingIsRefusedOrPlaysUpToTheCut) {
  test::TempDir dir;
  const auto size = static_cast<long>(fs::file_size(recording()));
  for (const long cut : {16L, 1000L, 300000L, size / 2, size - 100}) {
    SCOPED_TRACE("cut at " + std::to_string(cut));
    const std::string path = dir / ("cut" + std::to_string(cut) + ".oni");
    test::copyBytes(recording(), path, cut);
    const auto r = runCli({"live", path, "--no-window", "--no-render", "--out", dir / "out"});
    if (r.exitCode == 1) {  // refused: one line naming the file
      EXPECT_THAT(r.err, HasSubstr(path));
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    } else {
      ASSERT_EQ(r.exitCode, 0) << r.err;
      EXPECT_LE(readJson(dir / "out/stats.json")["frames"].get<std::size_t>(), kRecordingFrames);
    }
  }
}

TEST(CliLive, BadFrameStopsTheSessionNamingItOrIsSkippedAndCounted) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 3);
  test::writeText(dir / ("seq/" + test::frameName(1, "depth.png")), "not a PNG");
  const auto stopped =
      runCli({"live", dir / "seq", "--no-window", "--no-render", "--out", dir / "stopped"});
  EXPECT_EQ(stopped.exitCode, 1);
  EXPECT_THAT(stopped.err, HasSubstr("frame 1"));
  EXPECT_EQ(std::count(stopped.err.begin(), stopped.err.end(), '\n'), 1) << stopped.err;
  EXPECT_EQ(readJson(dir / "stopped/stats.json")["frames"], 1);  // what ran before it is kept

  const auto skipped = runCli({"live", dir / "seq", "--no-window", "--no-render",
                               "--skip-bad-frames", "--out", dir / "skipped"});
  ASSERT_EQ(skipped.exitCode, 0) << skipped.err;
  const json s = readJson(dir / "skipped/stats.json");
  EXPECT_EQ(s["frames"], 2);
  EXPECT_EQ(s["skipped_frames"], 1);
}

TEST(CliLive, WithoutNoWindowIsAOneLineUsageError) {
  const auto r = runCli({"live", recording()});
  EXPECT_EQ(r.exitCode, 2);
  EXPECT_THAT(r.err, HasSubstr("--no-window"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const auto help = runCli({"live", "--help"});
  EXPECT_EQ(help.exitCode, 0);
  EXPECT_THAT(help.out, HasSubstr("not available yet"));
  EXPECT_THAT(help.out, ::testing::Not(HasSubstr("debug-stage-delay")));  // for tests only
}

TEST(CliLive, OptionsThatCannotApplyAreOneLineErrors) {
  // The recording has no poses to give (bad input, 1); a render scale above 1 and --frames-out
  // without --out are usage errors (2).
  const auto given = runCli({"live", recording(), "--no-window", "--poses", "given"});
  EXPECT_EQ(given.exitCode, 1);
  EXPECT_THAT(given.err, HasSubstr("has no poses"));
  EXPECT_EQ(std::count(given.err.begin(), given.err.end(), '\n'), 1) << given.err;
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--render-scale", "2"},
                                              std::vector<std::string>{"--frames-out"}}) {
    std::vector<std::string> args{"live", recording(), "--no-window"};
    args.insert(args.end(), bad.begin(), bad.end());
    const auto r = runCli(args);
    EXPECT_EQ(r.exitCode, 2) << bad[0];
    EXPECT_THAT(r.err, HasSubstr(bad[0]));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

}  // namespace
}  // namespace geomr
