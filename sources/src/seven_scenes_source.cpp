// 7-Scenes / 3DMatch folders: frame-XXXXXX.color.{jpg,png}, frame-XXXXXX.depth.png (uint16 mm),
// frame-XXXXXX.pose.txt (4 x 4 camera-to-world), camera-intrinsics.txt (3 x 3).

#include <algorithm>
#include <filesystem>
#include <map>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "source_detail.hpp"

namespace geomr::detail {
namespace fs = std::filesystem;

namespace {

/// 7-Scenes ships no intrinsics file; these are its published depth intrinsics.
constexpr double kSevenScenesFocal = 585.0;

/// Parses "frame-000123.<suffix>" into 123; -1 for any other name.
long frameNumber(const std::string& name, const std::string& suffix) {
  const std::string prefix = "frame-";
  if (name.size() <= prefix.size() + suffix.size() || name.compare(0, prefix.size(), prefix) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return -1;
  }
  const std::string digits =
      name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) return -1;
  return std::stol(digits);
}

}  // namespace

std::unique_ptr<FrameSource> makeSevenScenesSource(const std::string& folder, bool colorOnly) {
  // Only names are listed here; images are decoded one frame at a time.
  std::map<long, FileFrame> byNumber;
  std::map<long, bool> hasPose;
  for (const auto& entry : fs::directory_iterator(folder)) {
    const std::string name = entry.path().filename().string();
    const std::string path = entry.path().string();
    if (long n = frameNumber(name, ".color.jpg"); n >= 0) byNumber[n].color = path;
    if (long n = frameNumber(name, ".color.png"); n >= 0) byNumber[n].color = path;
    if (long n = frameNumber(name, ".depth.png"); n >= 0 && !colorOnly) byNumber[n].depth = path;
    if (long n = frameNumber(name, ".pose.txt"); n >= 0) byNumber[n].poseFile = path;
  }
  std::vector<FileFrame> frames;
  bool allPoses = true;
  for (auto& [number, files] : byNumber) {
    // A frame is defined by its depth image (or by its colour image for colour-only folders).
    if (colorOnly ? files.color.empty() : files.depth.empty()) continue;
    if (files.color.empty()) {
      throw InputError("7-Scenes folder '" + folder + "': frame " + std::to_string(number) +
                       " has a depth image but no frame-XXXXXX.color.{jpg,png}");
    }
    files.timestamp = number / 30.0;  // Kinect v1 frame rate; the format stores no time
    allPoses = allPoses && !files.poseFile.empty();
    frames.push_back(std::move(files));
  }
  if (frames.empty()) throw InputError("7-Scenes folder '" + folder + "' has no frames");
  if (colorOnly && !allPoses) {
    throw InputError("colour-only folder '" + folder + "': every frame needs a .pose.txt");
  }
  if (!allPoses) {
    for (auto& f : frames) f.poseFile.clear();
  }

  SourceInfo info;
  info.format = colorOnly ? "color-only" : "7scenes";
  info.location = folder;
  info.hasDepth = !colorOnly;
  info.hasPoses = allPoses;
  info.depthScale = 1000.0;
  // Image size from the first frame; every other frame must match it.
  const cv::Mat first = readColorImage(frames.front().color);
  const fs::path intrinsicsFile = fs::path(folder) / "camera-intrinsics.txt";
  if (fs::exists(intrinsicsFile)) {
    info.color = readIntrinsicsFile(intrinsicsFile.string(), first.cols, first.rows);
    info.intrinsicsFromFile = true;
  } else {
    info.color = CameraIntrinsics::fromFocal(first.cols, first.rows, kSevenScenesFocal,
                                             kSevenScenesFocal, first.cols / 2.0, first.rows / 2.0);
  }
  // 7-Scenes colour and depth are not calibrated to each other; the usual practice (and the
  // dataset's) is to treat them as registered with the depth intrinsics.
  info.depth = info.color;
  return std::make_unique<FileListSource>(std::move(info), std::move(frames),
                                          DepthEncoding::LinearNo65535);
}

}  // namespace geomr::detail
