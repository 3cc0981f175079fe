#include "test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace geomr::test {
namespace fs = std::filesystem;

std::string dataPath(const std::string& relative) {
  return (fs::path(GEOMR_DATA_DIR) / relative).string();
}

TempDir::TempDir() {
  std::random_device rd;
  mPath = fs::temp_directory_path() /
          ("geomr-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
  fs::create_directories(mPath);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(mPath, ec);
}

void copyBytes(const std::string& from, const std::string& to, long count) {
  std::ifstream in(from, std::ios::binary);
  if (!in) throw std::runtime_error("test: cannot read " + from);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (count >= 0 && static_cast<std::size_t>(count) < bytes.size()) bytes.resize(count);
  std::ofstream out(to, std::ios::binary | std::ios::trunc);
  out << bytes;
}

void writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
}

namespace {
std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return {(std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()};
}
}  // namespace

CliResult runCli(const std::vector<std::string>& args) {
  TempDir tmp;
  std::string command = quote(GEOMR_CLI);
  for (const auto& a : args) command += " " + quote(a);
  command += " >" + quote(tmp / "out") + " 2>" + quote(tmp / "err") + " </dev/null";
  const int status = std::system(command.c_str());
  CliResult r;
  r.exitCode = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = slurp(tmp.path() / "out");
  r.err = slurp(tmp.path() / "err");
  return r;
}

}  // namespace geomr::test

namespace geomr::test {

std::string sevenScenesDir() { return dataPath("rgbd/7scenes-redkitchen"); }

std::string frameName(int index, const std::string& suffix) {
  char name[64];
  std::snprintf(name, sizeof name, "frame-%06d.%s", index, suffix.c_str());
  return name;
}

void copySevenScenes(const std::string& dest, int count) {
  fs::create_directories(dest);
  const fs::path src(sevenScenesDir());
  fs::copy_file(src / "camera-intrinsics.txt", fs::path(dest) / "camera-intrinsics.txt");
  for (int i = 0; i < count; ++i) {
    for (const char* suffix : {"color.jpg", "depth.png", "pose.txt"}) {
      fs::copy_file(src / frameName(i, suffix), fs::path(dest) / frameName(i, suffix));
    }
  }
}

}  // namespace geomr::test
