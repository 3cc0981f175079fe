#include "geomr/sources/frame_source.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/synthetic_source.hpp"
#include "source_detail.hpp"

namespace geomr {
namespace fs = std::filesystem;

double RgbdFrame::validDepthFraction() const {
  if (depth.empty()) return 0.0;
  return static_cast<double>(cv::countNonZero(depth > 0.0f)) / static_cast<double>(depth.total());
}

// ---------------------------------------------------------------------------------------------
// FrameSource

std::optional<RgbdFrame> FrameSource::next() {
  if (mInfo.frameCount && mCursor >= *mInfo.frameCount) return std::nullopt;
  const std::size_t index = mCursor++;
  std::optional<RgbdFrame> frame = decode(index);
  if (frame) finish(*frame);
  return frame;
}

RgbdFrame FrameSource::read(std::size_t index) {
  seek(index);
  std::optional<RgbdFrame> frame = next();
  if (!frame) throw PreconditionError("frame index " + std::to_string(index) + " past the end");
  return std::move(*frame);
}

void FrameSource::seek(std::size_t index) {
  if (index == mCursor) return;
  if (!mInfo.randomAccess) {
    throw PreconditionError("source '" + mInfo.location + "' (" + mInfo.format +
                            ") has no random access");
  }
  if (mInfo.frameCount && index >= *mInfo.frameCount) {
    throw PreconditionError("frame index " + std::to_string(index) + " out of range (source has " +
                            std::to_string(*mInfo.frameCount) + " frames)");
  }
  doSeek(index);
  mCursor = index;
}

void FrameSource::doSeek(std::size_t) {}

void FrameSource::applyOverrides(const SourceOverrides& o) {
  mOverrides = o;
  if (o.colorIntrinsics) mInfo.color = *o.colorIntrinsics;
  if (o.depthIntrinsics) mInfo.depth = *o.depthIntrinsics;
  if (o.colorIntrinsics || o.depthIntrinsics) mInfo.intrinsicsFromFile = true;
  if (o.depthToColor) mInfo.depthToColor = *o.depthToColor;
  if (o.depthScale) {
    if (!(*o.depthScale > 0.0) || !std::isfinite(*o.depthScale)) {
      throw InputError("depth scale override " + std::to_string(*o.depthScale) +
                       " (expected a finite number > 0, units per metre)");
    }
    mInfo.depthScale = *o.depthScale;
  }
  if (o.trajectory) {
    if (o.trajectory->empty()) {
      throw PreconditionError("SourceOverrides: trajectory '" + o.trajectoryName + "' is empty");
    }
    mInfo.hasPoses = true;
  }
}

void FrameSource::finish(RgbdFrame& frame) const {
  frame.colorIntrinsics = mInfo.color;
  frame.depthIntrinsics = mInfo.hasDepth ? mInfo.depth : mInfo.color;
  frame.depthToColor = mInfo.depthToColor;
  if (mOverrides.trajectory) frame.cameraToWorld = trajectoryPose(frame);
}

RigidTransform FrameSource::trajectoryPose(const RgbdFrame& frame) const {
  const Trajectory& poses = *mOverrides.trajectory;  // t strictly increasing
  const double t = mInfo.hasTimestamps ? frame.timestamp : static_cast<double>(frame.index);
  const auto after = std::lower_bound(poses.begin(), poses.end(), t,
                                      [](const StampedPose& p, double v) { return p.t < v; });
  auto nearest = poses.end();
  if (after != poses.end()) nearest = after;
  if (after != poses.begin() &&
      (nearest == poses.end() || t - std::prev(after)->t < nearest->t - t)) {
    nearest = std::prev(after);
  }
  if (nearest == poses.end() || !(std::abs(nearest->t - t) <= kTrajectoryMatchTolerance)) {
    std::ostringstream s;
    s << "trajectory '" << mOverrides.trajectoryName << "' has no pose within "
      << kTrajectoryMatchTolerance
      << (mInfo.hasTimestamps ? " s of its timestamp " : " of its frame number ")
      << std::setprecision(17) << t;
    throw FrameError(frame.index, s.str());
  }
  return nearest->cameraToWorld;
}

// ---------------------------------------------------------------------------------------------
// Detection

namespace {

bool startsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

/// Single frames named as in Open3D's sample data, e.g. TUM_color.png + TUM_depth.png.
struct SingleFrameName {
  const char* prefix;
  detail::SingleFrameKind kind;
};
constexpr SingleFrameName kSingleFrameNames[] = {{"TUM", detail::SingleFrameKind::Tum},
                                                 {"NYU", detail::SingleFrameKind::Nyu},
                                                 {"SUN", detail::SingleFrameKind::Sun}};

/// Finds `<prefix>_color.*` and `<prefix>_depth.*` in `folder`.
std::unique_ptr<FrameSource> trySingleFrame(const fs::path& folder) {
  for (const auto& name : kSingleFrameNames) {
    fs::path color, depth;
    for (const auto& entry : fs::directory_iterator(folder)) {
      const std::string stem = entry.path().stem().string();
      if (stem == std::string(name.prefix) + "_color") color = entry.path();
      if (stem == std::string(name.prefix) + "_depth") depth = entry.path();
    }
    if (!depth.empty()) {
      if (color.empty()) {
        throw InputError("single frame '" + depth.string() + "' has no " + name.prefix +
                         "_color image beside it");
      }
      return detail::makeSingleFrameSource(color.string(), depth.string(), name.kind);
    }
  }
  return nullptr;
}

bool hasFrameFiles(const fs::path& folder, const std::string& suffix) {
  for (const auto& entry : fs::directory_iterator(folder)) {
    const std::string n = entry.path().filename().string();
    if (startsWith(n, "frame-") && n.size() > suffix.size() &&
        n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0) {
      return true;
    }
  }
  return false;
}

std::unique_ptr<FrameSource> detect(const std::string& spec) {
  const std::string scheme = "openni2://";
  if (startsWith(spec, scheme)) return detail::makeOpenNI2Source("", spec.substr(scheme.size()));
  if (startsWith(spec, "synth://")) {
    return std::make_unique<SyntheticSource>(parseSyntheticSpec(spec), spec);
  }

  std::error_code ec;
  const fs::path path(spec);
  if (!fs::exists(path, ec)) throw InputError("source '" + spec + "' does not exist");

  if (fs::is_regular_file(path, ec)) {
    if (path.extension() == ".oni") return detail::makeOpenNI2Source(spec, "");
    // A single frame named by one of its files.
    if (auto single = trySingleFrame(path.has_parent_path() ? path.parent_path() : "."); single) {
      return single;
    }
    throw InputError("source '" + spec +
                     "' is a file of unknown kind (expected a .oni recording or a single frame "
                     "named TUM_/NYU_/SUN_depth beside its _color image)");
  }

  if (fs::exists(path / "rgb.txt") && fs::exists(path / "depth.txt")) {
    return detail::makeTumSource(spec);
  }
  if (fs::exists(path / "trajectory.log") ||
      (fs::is_directory(path / "color") && fs::is_directory(path / "depth"))) {
    return detail::makeRedwoodSource(spec);
  }
  if (hasFrameFiles(path, ".depth.png")) return detail::makeSevenScenesSource(spec, false);
  if (hasFrameFiles(path, ".pose.txt") &&
      (hasFrameFiles(path, ".color.jpg") || hasFrameFiles(path, ".color.png"))) {
    return detail::makeSevenScenesSource(spec, true);
  }
  if (auto single = trySingleFrame(path); single) return single;
  throw InputError("folder '" + spec +
                   "' has no known layout (expected rgb.txt + depth.txt (TUM), trajectory.log or "
                   "color/ + depth/ (Redwood), frame-XXXXXX.depth.png (7-Scenes), "
                   "frame-XXXXXX.color.* + .pose.txt (colour-only), or TUM_/NYU_/SUN_depth "
                   "(single frame))");
}

}  // namespace

std::unique_ptr<FrameSource> openSource(const std::string& spec, const SourceOverrides& overrides) {
  std::unique_ptr<FrameSource> source = detect(spec);
  source->applyOverrides(overrides);
  source->info().color.validate("source '" + spec + "' colour camera");
  if (source->info().hasDepth) source->info().depth.validate("source '" + spec + "' depth camera");
  return source;
}

// ---------------------------------------------------------------------------------------------
// Calibration files

CameraIntrinsics readIntrinsicsFile(const std::string& path, int width, int height) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError("intrinsics file '" + path + "' does not exist");
  }
  CameraIntrinsics k;
  if (fs::path(path).extension() == ".json") {
    // Open3D PinholeCameraIntrinsic: {"width", "height", "intrinsic_matrix": 9 numbers,
    // column-major}.
    std::ifstream in(path);
    nlohmann::json j;
    try {
      in >> j;
      const auto& m = j.at("intrinsic_matrix");
      if (!m.is_array() || m.size() != 9)
        throw std::runtime_error("intrinsic_matrix needs 9 numbers");
      k = CameraIntrinsics::fromFocal(j.at("width").get<int>(), j.at("height").get<int>(),
                                      m[0].get<double>(), m[4].get<double>(), m[6].get<double>(),
                                      m[7].get<double>());
    } catch (const std::exception& e) {
      throw InputError("intrinsics file '" + path +
                       "': expected Open3D JSON with width, height, intrinsic_matrix (" + e.what() +
                       ")");
    }
  } else {
    const auto lines = detail::readNumberLines(path, "intrinsics file");
    std::vector<double> v;
    for (const auto& l : lines) {
      if (l.values.size() != 3) {
        throw InputError("intrinsics file '" + path + "':" + std::to_string(l.lineNumber) +
                         ": expected 3 numbers per row of a 3 x 3 camera matrix, got " +
                         std::to_string(l.values.size()));
      }
      v.insert(v.end(), l.values.begin(), l.values.end());
    }
    if (v.size() != 9) {
      throw InputError("intrinsics file '" + path + "': expected a 3 x 3 camera matrix, got " +
                       std::to_string(lines.size()) + " rows");
    }
    k = CameraIntrinsics::fromFocal(width, height, v[0], v[4], v[2], v[5]);
  }
  if (width > 0) k.width = width;
  if (height > 0) k.height = height;
  if (k.width > 0) k.validate("intrinsics file '" + path + "'");
  return k;
}

RigidTransform readTransformFile(const std::string& path) {
  return RigidTransform::fromMatrix(detail::readMatrix4(path, "transform file"),
                                    "transform file '" + path + "'");
}

// ---------------------------------------------------------------------------------------------
// readFrames

ReadSummary readFrames(FrameSource& source, const ReadOptions& options,
                       const std::function<bool(const RgbdFrame&)>& visit,
                       const std::function<void(const FrameError&)>& onSkip) {
  if (options.last && *options.last < options.first) {
    throw PreconditionError("frame range end before its start");
  }
  ReadSummary summary;
  if (options.first != source.position()) {
    if (source.info().randomAccess) {
      source.seek(options.first);
    } else {
      // Streams skip forward by decoding.
      while (source.position() < options.first) {
        try {
          if (!source.next()) return summary;
        } catch (const FrameError&) {
        }
      }
    }
  }
  while (!options.last || source.position() < *options.last) {
    std::optional<RgbdFrame> frame;
    try {
      frame = source.next();
    } catch (const FrameError& e) {
      if (!options.skipBadFrames) throw;
      ++summary.framesSkipped;
      if (onSkip) onSkip(e);
      continue;
    }
    if (!frame) break;
    ++summary.framesRead;
    if (!visit(*frame)) break;
  }
  return summary;
}

// ---------------------------------------------------------------------------------------------
// detail

namespace detail {

void forEachDataLine(const std::string& path, const std::string& what,
                     const std::function<void(const std::string&, int)>& visit) {
  std::ifstream in(path);
  if (!in) throw InputError(what + " '" + path + "' cannot be opened");
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    visit(line, number);
  }
}

std::vector<NumberLine> readNumberLines(const std::string& path, const std::string& what) {
  std::vector<NumberLine> lines;
  forEachDataLine(path, what, [&](const std::string& line, int number) {
    std::istringstream tokens(line);
    NumberLine parsed{number, {}};
    std::string token;
    while (tokens >> token) {
      char* end = nullptr;
      const double value = std::strtod(token.c_str(), &end);
      if (end == token.c_str() || *end != '\0') {
        throw InputError(what + " '" + path + "':" + std::to_string(number) + ": '" + token +
                         "' is not a number");
      }
      parsed.values.push_back(value);
    }
    lines.push_back(std::move(parsed));
  });
  return lines;
}

Eigen::Matrix4d readMatrix4(const std::string& path, const std::string& what) {
  const auto lines = readNumberLines(path, what);
  if (lines.size() != 4) {
    throw InputError(what + " '" + path + "': expected 4 rows of a 4 x 4 matrix, got " +
                     std::to_string(lines.size()));
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (lines[r].values.size() != 4) {
      throw InputError(what + " '" + path + "':" + std::to_string(lines[r].lineNumber) +
                       ": expected 4 numbers, got " + std::to_string(lines[r].values.size()));
    }
    for (int c = 0; c < 4; ++c) m(r, c) = lines[r].values[c];
  }
  return m;
}

void requireSize(const cv::Mat& image, int width, int height, std::size_t index,
                 const std::string& path, const char* what) {
  if (image.cols != width || image.rows != height) {
    throw FrameError(index, std::string(what) + " '" + path + "' is " + std::to_string(image.cols) +
                                " x " + std::to_string(image.rows) + ", expected " +
                                std::to_string(width) + " x " + std::to_string(height));
  }
}

}  // namespace detail
}  // namespace geomr
