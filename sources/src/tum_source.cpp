// TUM RGB-D folders: rgb.txt and depth.txt ("timestamp filename" lines), optional groundtruth.txt
// ("timestamp tx ty tz qx qy qz qw", camera-to-world of the colour camera's optical centre), depth
// uint16 with 5000 units per metre, registered to colour. Colour and depth are associated by
// nearest timestamp as in TUM's associate.py.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "source_detail.hpp"

namespace geomr::detail {
namespace fs = std::filesystem;

namespace {

/// ROS / TUM default intrinsics (Freiburg-specific calibrations come in via overrides).
constexpr double kTumFocal = 525.0, kTumCx = 319.5, kTumCy = 239.5;
constexpr double kMaxAssociationGap = 0.02;  // seconds, associate.py's default
constexpr double kMaxPoseGap = 0.1;          // seconds between bracketing ground-truth samples

struct Stamped {
  double time;
  std::string file;
};

std::string where(const std::string& path, int line) {
  return "TUM list '" + path + "':" + std::to_string(line);
}

/// Reads "timestamp filename" lines; timestamps must increase.
std::vector<Stamped> readList(const fs::path& folder, const std::string& name) {
  const std::string path = (folder / name).string();
  std::vector<Stamped> list;
  forEachDataLine(path, "TUM list", [&](const std::string& line, int number) {
    std::istringstream tokens(line);
    std::string stamp, file;
    if (!(tokens >> stamp >> file)) {
      throw InputError(where(path, number) + ": expected 'timestamp filename'");
    }
    char* end = nullptr;
    const double t = std::strtod(stamp.c_str(), &end);
    if (*end != '\0' || !std::isfinite(t)) {
      throw InputError(where(path, number) + ": '" + stamp + "' is not a timestamp");
    }
    if (!list.empty() && t <= list.back().time) {
      throw InputError(where(path, number) + ": timestamp " + stamp +
                       " does not increase (non-monotonic timestamps)");
    }
    list.push_back({t, (folder / file).string()});
  });
  if (list.empty()) throw InputError("TUM list '" + path + "' has no entries");
  return list;
}

struct PoseSample {
  double time;
  Eigen::Quaterniond rotation;
  Eigen::Vector3d translation;
};

std::vector<PoseSample> readGroundTruth(const std::string& path) {
  std::vector<PoseSample> samples;
  for (const auto& l : readNumberLines(path, "TUM ground truth")) {
    if (l.values.size() != 8) {
      throw InputError("TUM ground truth '" + path + "':" + std::to_string(l.lineNumber) +
                       ": expected 8 numbers (t tx ty tz qx qy qz qw), got " +
                       std::to_string(l.values.size()));
    }
    const auto& v = l.values;
    const std::string what = "TUM ground truth '" + path + "':" + std::to_string(l.lineNumber);
    const RigidTransform pose =
        RigidTransform::fromQuaternion(v[4], v[5], v[6], v[7], {v[1], v[2], v[3]}, what);
    if (!samples.empty() && v[0] <= samples.back().time) {
      throw InputError(what + ": timestamp does not increase (non-monotonic timestamps)");
    }
    samples.push_back({v[0], Eigen::Quaterniond(pose.rotation()), pose.translation()});
  }
  return samples;
}

/// Pose at time t, interpolated (slerp / linear) between the bracketing samples.
std::optional<RigidTransform> poseAt(const std::vector<PoseSample>& samples, double t) {
  auto after = std::lower_bound(samples.begin(), samples.end(), t,
                                [](const PoseSample& s, double time) { return s.time < time; });
  if (after == samples.end() || after == samples.begin()) {
    if (after != samples.end() && std::abs(after->time - t) < 1e-9) {
      return RigidTransform(after->rotation.toRotationMatrix(), after->translation);
    }
    return std::nullopt;
  }
  const PoseSample& a = *(after - 1);
  const PoseSample& b = *after;
  if (b.time - a.time > kMaxPoseGap) return std::nullopt;
  const double s = (t - a.time) / (b.time - a.time);
  return RigidTransform(a.rotation.slerp(s, b.rotation).toRotationMatrix(),
                        (1.0 - s) * a.translation + s * b.translation);
}

/// associate.py: all pairs closer than the gap, greedily matched by smallest difference.
std::vector<std::pair<std::size_t, std::size_t>> associate(const std::vector<Stamped>& rgb,
                                                           const std::vector<Stamped>& depth) {
  struct Candidate {
    double diff;
    std::size_t r, d;
  };
  std::vector<Candidate> candidates;
  std::size_t start = 0;
  for (std::size_t r = 0; r < rgb.size(); ++r) {
    while (start < depth.size() && depth[start].time < rgb[r].time - kMaxAssociationGap) ++start;
    for (std::size_t d = start;
         d < depth.size() && depth[d].time < rgb[r].time + kMaxAssociationGap; ++d) {
      candidates.push_back({std::abs(rgb[r].time - depth[d].time), r, d});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.diff < b.diff || (a.diff == b.diff && a.r < b.r);
  });
  std::vector<bool> usedR(rgb.size()), usedD(depth.size());
  std::vector<std::pair<std::size_t, std::size_t>> matches;
  for (const auto& c : candidates) {
    if (usedR[c.r] || usedD[c.d]) continue;
    usedR[c.r] = usedD[c.d] = true;
    matches.emplace_back(c.r, c.d);
  }
  std::sort(matches.begin(), matches.end());
  return matches;
}

}  // namespace

std::unique_ptr<FrameSource> makeTumSource(const std::string& folder) {
  const fs::path root(folder);
  const auto rgb = readList(root, "rgb.txt");
  const auto depth = readList(root, "depth.txt");
  std::vector<PoseSample> groundTruth;
  const fs::path gtFile = root / "groundtruth.txt";
  if (fs::exists(gtFile)) groundTruth = readGroundTruth(gtFile.string());

  std::vector<FileFrame> frames;
  for (const auto& [r, d] : associate(rgb, depth)) {
    FileFrame f;
    f.color = rgb[r].file;
    f.depth = depth[d].file;
    f.timestamp = rgb[r].time;
    if (!groundTruth.empty()) f.pose = poseAt(groundTruth, rgb[r].time);
    frames.push_back(std::move(f));
  }
  if (frames.empty()) {
    throw InputError("TUM folder '" + folder + "': no colour and depth timestamps within " +
                     std::to_string(kMaxAssociationGap) + " s of each other");
  }

  SourceInfo info;
  info.format = "tum";
  info.hasTimestamps = true;
  info.location = folder;
  info.hasPoses = !groundTruth.empty();
  info.depthScale = 5000.0;
  const cv::Mat first = readColorImage(frames.front().color);
  info.color =
      CameraIntrinsics::fromFocal(first.cols, first.rows, kTumFocal, kTumFocal, kTumCx, kTumCy);
  info.depth = info.color;  // TUM depth is registered to colour
  return std::make_unique<FileListSource>(std::move(info), std::move(frames),
                                          DepthEncoding::Linear);
}

}  // namespace geomr::detail
