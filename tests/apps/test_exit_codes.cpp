// The exit codes of every geomr command (issue 18 item 8, docs/design.md section 11): 0 success,
// 1 bad input (files, data, devices, output paths), 2 usage (unknown flags, values that do not
// parse or are out of range), 3 internal error. Each failure is one line on stderr.
//
// Exit 3 has no case here: it is kept for bugs, and no input may reach it (the bad-input tests
// of every reader check that no "internal error" comes out of user data).

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::dataPath;
using test::runCli;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using Args = std::vector<std::string>;

/// "geomr a b c" for failure messages.
std::string joined(const Args& args) {
  std::string s = "geomr";
  for (const std::string& a : args) s += " " + a;
  return s;
}

std::size_t lines(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

/// Runs `args`, expects `code` and one stderr line starting with `prefix` and holding each of
/// `needles`.
void expectFailure(const Args& args, int code, const std::string& prefix,
                   const std::vector<std::string>& needles) {
  const test::CliResult r = runCli(args);
  EXPECT_EQ(r.exitCode, code) << joined(args) << ": " << r.err;
  EXPECT_THAT(r.err, StartsWith(prefix)) << joined(args);
  EXPECT_EQ(lines(r.err), 1u) << joined(args) << ": " << r.err;
  for (const std::string& n : needles) EXPECT_THAT(r.err, HasSubstr(n)) << joined(args);
}

constexpr const char* kUsage = "geomr: usage error: ";
constexpr const char* kInput = "geomr: error: ";

TEST(ExitCodes, HelpAndVersionAreSuccess) {
  for (const Args& args :
       {Args{"--help"}, Args{"fuse", "--help"}, Args{"track", "--help"}, Args{"env", "--help"},
        Args{"env-eval", "--help"}, Args{"synth", "--help"}, Args{"ibl", "dfg", "--help"}}) {
    const test::CliResult r = runCli(args);
    EXPECT_EQ(r.exitCode, 0) << joined(args) << ": " << r.err;
    EXPECT_TRUE(r.err.empty()) << joined(args) << ": " << r.err;
    // The footer documents the codes in every help page.
    EXPECT_THAT(r.out, HasSubstr("Exit codes: 0 success; 1 bad input")) << joined(args);
    EXPECT_THAT(r.out, HasSubstr("3 internal error")) << joined(args);
  }
  const test::CliResult v = runCli({"--version"});
  EXPECT_EQ(v.exitCode, 0);
  EXPECT_FALSE(v.out.empty());
}

TEST(ExitCodes, MissingFilesAreInputErrors) {
  test::TempDir dir;
  const std::string missing = dir / "missing";
  expectFailure({"info", missing}, 1, kInput, {missing});
  expectFailure({"fuse", missing, "--out", dir / "m.ply"}, 1, kInput, {missing});
  expectFailure({"track", missing, "--out", dir / "t.txt"}, 1, kInput, {missing});
  expectFailure({"env", missing, "--out", dir / "e"}, 1, kInput, {missing});
  expectFailure({"normals-eval", missing, "--out", dir / "n"}, 1, kInput, {missing});
  expectFailure({"render", missing + ".yaml", "--out", dir / "r"}, 1, kInput, {missing});
  expectFailure({"inpaint", missing + ".hdr", "--mask", missing + ".png", "--out", dir / "i.hdr"},
                1, kInput, {missing});
  expectFailure({"ibl", "prefilter", missing + ".hdr", "--out", dir / "p"}, 1, kInput, {missing});
  EXPECT_FALSE(fs::exists(dir / "m.ply"));
  EXPECT_FALSE(fs::exists(dir / "t.txt"));
}

TEST(ExitCodes, UnknownFlagsAreUsageErrors) {
  test::TempDir dir;
  const std::string seq = test::sevenScenesDir();
  for (const Args& args :
       {Args{"info", seq, "--bogus"}, Args{"fuse", seq, "--out", dir / "m.ply", "--bogus"},
        Args{"track", seq, "--out", dir / "t.txt", "--bogus"},
        Args{"env", seq, "--out", dir / "e", "--bogus"},
        Args{"synth", "--out", dir / "s", "--bogus"}, Args{"frobnicate"}}) {
    expectFailure(args, 2, kUsage, {"see 'geomr"});
  }
  // The message points at the help of the command being parsed.
  expectFailure({"fuse", seq, "--out", dir / "m.ply", "--bogus"}, 2, kUsage,
                {"--bogus", "(see 'geomr fuse --help')"});
  // A value that does not parse.
  expectFailure({"fuse", seq, "--out", dir / "m.ply", "--voxel", "big"}, 2, kUsage, {"--voxel"});
  expectFailure({"info", seq, "--max-frames", "-1"}, 2, kUsage, {"--max-frames"});
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(ExitCodes, OutOfRangeValuesAreUsageErrorsNamingTheRange) {
  test::TempDir dir;
  const std::string seq = test::sevenScenesDir();
  const std::string pano = dataPath("panoramas/st_fagans_interior_512.hdr");
  struct Case {
    Args args;
    std::vector<std::string> needles;  // the flag and its range
  };
  const std::vector<Case> cases = {
      // Issue 20 C: fuse --voxel 1e-5 and 1e-6 were an InputError and an internal error.
      {{"fuse", seq, "--out", dir / "m.ply", "--voxel", "1e-5"}, {"--voxel", "0.0001 to 10 m"}},
      {{"fuse", seq, "--out", dir / "m.ply", "--voxel", "1e-6"}, {"--voxel", "0.0001 to 10 m"}},
      {{"fuse", seq, "--out", dir / "m.ply", "--voxel", "nan"}, {"--voxel", "0.0001 to 10 m"}},
      {{"fuse", seq, "--out", dir / "m.ply", "--max-depth", "1e6"}, {"--max-depth", "0.1 to 1000"}},
      // A range that depends on another option: checked by the options, named by the flags.
      {{"fuse", seq, "--out", dir / "m.ply", "--trunc", "0.001"}, {"--trunc", "at least 2 voxels"}},
      {{"fuse", seq, "--out", dir / "m.stl"}, {"--out", "expected .ply, .obj or .glb"}},
      {{"track", seq, "--out", dir / "t.txt", "--voxel", "20"}, {"--voxel", "0.0001 to 10 m"}},
      {{"track", seq, "--out", dir / "t.txt", "--icp-angle", "120"},
       {"--icp-angle", "0.001 to 90"}},
      {{"env", seq, "--out", dir / "e", "--size", "100000"}, {"--size", "0 to 2048"}},
      {{"env", seq, "--out", dir / "e", "--every", "-1"}, {"--every", "0 to 1000000"}},
      {{"env", seq, "--out", dir / "e", "--size", "15"}, {"--size", "faceSize 15"}},
      {{"env-eval", pano, "--out", dir / "v", "--width", "100000"}, {"--width", "8 to 4096"}},
      {{"env-eval", pano, "--out", dir / "v", "--frames", "1000000"}, {"--frames", "1 to 10000"}},
      {{"env-eval", pano, "--out", dir / "v", "--size", "15"}, {"--size", "even"}},
      // A camera path outside the sphere was a broken precondition (an internal error).
      {{"env-eval", pano, "--out", dir / "v", "--room-radius", "0.1"},
       {"--room-radius", "1 to 10000 m"}},
      {{"synth", "--out", dir / "s", "--frames", "0"}, {"--frames", "1 to 100000"}},
      {{"synth", "--out", dir / "s", "--width", "8"}, {"--width", "16 to 4096"}},
      {{"synth", "--out", dir / "s", "--sweep", "400"}, {"--sweep", "-360 to 360"}},
      {{"normals-eval", seq, "--out", dir / "n", "--normal-radius", "99"},
       {"--normal-radius", "1 to 15"}},
      {{"normals-eval", seq, "--out", dir / "n", "--max-deg", "0"}, {"--max-deg", "0.1 to 180"}},
      {{"info", seq, "--max-frames", "0"}, {"--max-frames", "1 to 1000000000"}},
      {{"ibl", "dfg", "--out", dir / "d.exr", "--size", "100000"}, {"--size", "1 to"}},
  };
  for (const Case& c : cases) expectFailure(c.args, 2, kUsage, c.needles);
  // Usage errors are found before anything is read or written.
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(ExitCodes, HelpShowsTheRanges) {
  const test::CliResult fuse = runCli({"fuse", "--help"});
  EXPECT_THAT(fuse.out, HasSubstr("in [0.0001, 10] m"));
  EXPECT_THAT(fuse.out, HasSubstr("2 to 64 voxels"));
  EXPECT_THAT(fuse.out, HasSubstr(".ply, .obj or .glb"));
  const test::CliResult env = runCli({"env", "--help"});
  EXPECT_THAT(env.out, HasSubstr("even, 2 to 2048"));
  const test::CliResult synth = runCli({"synth", "--help"});
  EXPECT_THAT(synth.out, HasSubstr("INT in [1 - 100000]"));
}

TEST(ExitCodes, ReportsCarryTheVersionAndCommandLine) {
  test::TempDir dir;
  const Args args = {"info", test::sevenScenesDir(), "--json", "--max-frames", "1"};
  const test::CliResult r = runCli(args);
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const test::CliResult version = runCli({"--version"});
  EXPECT_THAT(version.out, HasSubstr(j["geomr_version"].get<std::string>()));
  // The command line as a shell reads it back: the program, then every argument.
  const std::string line = j["command_line"].get<std::string>();
  EXPECT_THAT(line, HasSubstr(" info " + test::sevenScenesDir() + " --json --max-frames 1"));
  EXPECT_THAT(line, HasSubstr("geomr"));

  // A word with a space or a quote is quoted, as a POSIX shell reads it back.
  const std::string spaced = dir / "a b's";
  test::copySevenScenes(spaced, 1);
  const test::CliResult q = runCli({"info", spaced, "--json"});
  ASSERT_EQ(q.exitCode, 0) << q.err;
  EXPECT_THAT(nlohmann::json::parse(q.out)["command_line"].get<std::string>(),
              HasSubstr(" info '" + dir.path().string() + "/a b'\\''s' --json"));
}

}  // namespace
}  // namespace geomr
