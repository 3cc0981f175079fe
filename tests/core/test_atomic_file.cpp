// Atomic outputs (core/atomic_file.hpp): complete files or none, per-run temporary names, a full
// disk reported with the operating system's reason (issue 20, item 4).

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "file_size_limit.hpp"
#include "geomr/core/atomic_file.hpp"
#include "geomr/core/image_io.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::size_t entriesIn(const fs::path& dir) {
  return static_cast<std::size_t>(
      std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

TEST(AtomicFile, PartialPathIsPerProcessBesideTheTargetWithItsExtension) {
  EXPECT_EQ(partialPath("/out/dir/frame-000001.depth.png"),
            "/out/dir/frame-000001.depth." + std::to_string(::getpid()) + ".partial.png");
  EXPECT_EQ(partialPath("mesh.ply"), "mesh." + std::to_string(::getpid()) + ".partial.ply");
  EXPECT_EQ(partialPath("/out/README"), "/out/README." + std::to_string(::getpid()) + ".partial");
}

TEST(AtomicFile, WritesTheBytesAndLeavesNoTemporaryFile) {
  test::TempDir dir;
  const std::string bytes("binary\0data\n", 12);
  writeFileAtomic(dir / "a.bin", bytes);
  EXPECT_EQ(readAll(dir / "a.bin"), bytes);
  writeFileAtomic(dir / "a.bin", "replaced");
  EXPECT_EQ(readAll(dir / "a.bin"), "replaced");
  EXPECT_EQ(entriesIn(dir.path()), 1u);
}

TEST(AtomicFile, AFullDiskIsAnErrorWithItsReasonAndKeepsTheOldFile) {
  // A short write must never become a short file: the old content stays, no temporary file is
  // left, and the message carries the system's reason (not "Success").
  test::TempDir dir;
  writeFileAtomic(dir / "keep.txt", "old content");
  std::string msg;
  {
    const test::FileSizeLimit limit(1000);
    msg = test::inputErrorOf([&] { writeFileAtomic(dir / "keep.txt", std::string(5000, 'x')); });
  }
  EXPECT_THAT(msg, HasSubstr("cannot write '" + (dir / "keep.txt") + "': File too large"));
  EXPECT_EQ(readAll(dir / "keep.txt"), "old content");
  EXPECT_EQ(entriesIn(dir.path()), 1u);
}

TEST(AtomicFile, ImagesToAFullDiskAreErrorsAndLeaveNothing) {
  test::TempDir dir;
  cv::Mat noise(256, 256, CV_8UC3);
  cv::randu(noise, 0, 255);  // incompressible: the PNG is about 200 KB
  std::string msg;
  {
    const test::FileSizeLimit limit(4096);
    msg = test::inputErrorOf([&] { writeImageAtomic(dir / "noise.png", noise); });
  }
  EXPECT_THAT(msg, HasSubstr("'" + (dir / "noise.png") + "': File too large"));
  EXPECT_EQ(entriesIn(dir.path()), 0u);
}

TEST(AtomicFile, RenameFailuresKeepTheRealReason) {
  // The rename's error used to be overwritten by the cleanup's ("cannot rename ...: Success").
  test::TempDir dir;
  fs::create_directories(dir / "target/child");  // a non-empty folder cannot be replaced
  const std::string msg = test::inputErrorOf([&] { writeFileAtomic(dir / "target", "bytes"); });
  EXPECT_THAT(msg, HasSubstr("cannot rename '"));
  EXPECT_THAT(msg, HasSubstr("' to '" + (dir / "target") + "': "));
  EXPECT_THAT(msg, ::testing::Not(HasSubstr("Success")));
  EXPECT_EQ(entriesIn(dir.path()), 1u);  // the folder; the temporary file is gone
}

TEST(AtomicFile, AMissingFolderIsAnErrorNamingTheTarget) {
  test::TempDir dir;
  EXPECT_THAT(test::inputErrorOf([&] { writeFileAtomic(dir / "no/such/x.json", "{}"); }),
              HasSubstr("cannot write '" + (dir / "no/such/x.json") + "': No such file"));
}

}  // namespace
}  // namespace geomr
