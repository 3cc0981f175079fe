#pragma once
// Shared helpers of the GeoMR tests.

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "geomr/core/error.hpp"

namespace geomr::test {

/// The message of the InputError that `f` throws ("" and a test failure when it throws none).
template <typename F>
std::string inputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError";
  return {};
}

/// Absolute path of `relative` inside the repository's bundled data folder (data/).
std::string dataPath(const std::string& relative);

/// A fresh temporary folder, removed with its contents when the object goes.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return mPath; }
  std::string operator/(const std::string& name) const { return (mPath / name).string(); }

 private:
  std::filesystem::path mPath;
};

/// Copies `count` bytes of `from` (all when count < 0) to `to`.
void copyBytes(const std::string& from, const std::string& to, long count = -1);
void writeText(const std::string& path, const std::string& text);

/// Result of running the geomr binary.
struct CliResult {
  int exitCode = -1;
  std::string out;  ///< stdout
  std::string err;  ///< stderr
};
/// Runs the built `geomr` binary with `args` (each shell-quoted), capturing stdout and stderr.
CliResult runCli(const std::vector<std::string>& args);

}  // namespace geomr::test

namespace geomr::test {

/// The bundled 7-Scenes folder (real Kinect v1 frames).
std::string sevenScenesDir();
/// Copies the first `count` frames (colour, depth, pose) of the bundled 7-Scenes folder and its
/// camera-intrinsics.txt into `dest`.
void copySevenScenes(const std::string& dest, int count);
/// "frame-000003.<suffix>" for index 3.
std::string frameName(int index, const std::string& suffix);

}  // namespace geomr::test
