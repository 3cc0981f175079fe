// Redwood / Open3D folders: color/ (or image/) and depth/ (uint16 mm), sorted by file name, and an
// optional trajectory.log (per frame: a metadata line, then a 4 x 4 camera-to-world matrix) and
// camera_intrinsic.json (Open3D PinholeCameraIntrinsic).

#include <algorithm>
#include <filesystem>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "source_detail.hpp"

namespace geomr::detail {
namespace fs = std::filesystem;

namespace {

/// PrimeSense defaults, as Open3D's PinholeCameraIntrinsicParameters::PrimeSenseDefault.
constexpr double kPrimeSenseFocal = 525.0, kPrimeSenseCx = 319.5, kPrimeSenseCy = 239.5;

std::vector<std::string> listImages(const fs::path& dir) {
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string ext = entry.path().extension().string();
    if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

/// trajectory.log: blocks of 5 lines, "id0 id1 frame" then four matrix rows.
std::vector<RigidTransform> readTrajectoryLog(const std::string& path) {
  const auto lines = readNumberLines(path, "trajectory log");
  if (lines.size() % 5 != 0) {
    throw InputError("trajectory log '" + path + "': " + std::to_string(lines.size()) +
                     " lines is not a multiple of 5 (metadata line + 4 matrix rows per frame)");
  }
  std::vector<RigidTransform> poses;
  for (std::size_t b = 0; b < lines.size(); b += 5) {
    if (lines[b].values.size() != 3) {
      throw InputError("trajectory log '" + path + "':" + std::to_string(lines[b].lineNumber) +
                       ": expected a metadata line of 3 numbers");
    }
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
      const auto& row = lines[b + 1 + r];
      if (row.values.size() != 4) {
        throw InputError("trajectory log '" + path + "':" + std::to_string(row.lineNumber) +
                         ": expected 4 numbers, got " + std::to_string(row.values.size()));
      }
      for (int c = 0; c < 4; ++c) m(r, c) = row.values[c];
    }
    poses.push_back(RigidTransform::fromMatrix(
        m, "trajectory log '" + path + "':" + std::to_string(lines[b + 1].lineNumber)));
  }
  return poses;
}

}  // namespace

std::unique_ptr<FrameSource> makeRedwoodSource(const std::string& folder) {
  const fs::path root(folder);
  const fs::path colorDir = fs::is_directory(root / "color") ? root / "color" : root / "image";
  if (!fs::is_directory(colorDir) || !fs::is_directory(root / "depth")) {
    throw InputError("Redwood folder '" + folder + "' needs color/ (or image/) and depth/");
  }
  const auto colors = listImages(colorDir);
  const auto depths = listImages(root / "depth");
  if (colors.empty()) throw InputError("Redwood folder '" + folder + "': color/ has no images");
  if (colors.size() != depths.size()) {
    throw InputError("Redwood folder '" + folder + "': " + std::to_string(colors.size()) +
                     " colour images but " + std::to_string(depths.size()) + " depth images");
  }
  std::vector<RigidTransform> poses;
  const fs::path log = root / "trajectory.log";
  if (fs::exists(log)) {
    poses = readTrajectoryLog(log.string());
    if (poses.size() != colors.size()) {
      throw InputError("trajectory log '" + log.string() + "' has " + std::to_string(poses.size()) +
                       " poses for " + std::to_string(colors.size()) + " frames");
    }
  }
  std::vector<FileFrame> frames(colors.size());
  for (std::size_t i = 0; i < colors.size(); ++i) {
    frames[i].color = colors[i];
    frames[i].depth = depths[i];
    frames[i].timestamp = i / 30.0;
    if (!poses.empty()) frames[i].pose = poses[i];
  }

  SourceInfo info;
  info.format = "redwood";
  info.location = folder;
  info.hasPoses = !poses.empty();
  info.depthScale = 1000.0;
  const cv::Mat first = readColorImage(colors.front());
  const fs::path intrinsics = root / "camera_intrinsic.json";
  if (fs::exists(intrinsics)) {
    info.color = readIntrinsicsFile(intrinsics.string());
    info.intrinsicsFromFile = true;
  } else {
    info.color = CameraIntrinsics::fromFocal(first.cols, first.rows, kPrimeSenseFocal,
                                             kPrimeSenseFocal, kPrimeSenseCx, kPrimeSenseCy);
  }
  info.depth = info.color;  // Redwood depth is registered to colour
  return std::make_unique<FileListSource>(std::move(info), std::move(frames),
                                          DepthEncoding::Linear);
}

}  // namespace geomr::detail
