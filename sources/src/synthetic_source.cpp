#include "geomr/sources/synthetic_source.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <mutex>
#include <set>
#include <sstream>
#include <string_view>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "synthetic_scene.hpp"

namespace geomr {

namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr std::string_view kScheme = "synth://";
constexpr int kMinImageSize = 16, kMaxImageSize = 4096;  ///< pixels
/// The image width at which the default focal length holds: a spec's `width` scales the focal
/// length by width / kDefaultWidth, keeping the field of view.
constexpr int kDefaultWidth = 640;

/// What is wrong with `o`, naming the field as the spec keys do; empty when nothing is.
std::string firstProblem(const SyntheticSourceOptions& o) {
  std::ostringstream s;
  const auto imageSize = [&](const char* name, int value) {
    s << name << " = " << value << " (expected " << kMinImageSize << ".." << kMaxImageSize
      << " pixels)";
  };
  if (o.frames < 1) {
    s << "frames = " << o.frames << " (expected an integer >= 1)";
  } else if (o.width < kMinImageSize || o.width > kMaxImageSize) {
    imageSize("width", o.width);
  } else if (o.height < kMinImageSize || o.height > kMaxImageSize) {
    imageSize("height", o.height);
  } else if (!(o.focal > 0) || !std::isfinite(o.focal)) {
    s << "focal = " << o.focal << " (expected > 0 pixels)";
  } else if (!(o.distance > 0.3) || !std::isfinite(o.distance)) {
    s << "distance = " << o.distance << " (expected > 0.3 metres)";
  } else if (!(o.cameraHeight > 0.8) || !std::isfinite(o.cameraHeight)) {
    s << "cameraHeight = " << o.cameraHeight << " (expected above the table, > 0.8 metres)";
  } else if (!std::isfinite(o.sweepDeg) || std::abs(o.sweepDeg) > 360) {
    s << "sweepDeg = " << o.sweepDeg << " (expected -360..360 degrees)";
  } else if (!(o.depthFocalScale >= 0.5 && o.depthFocalScale <= 2.0)) {
    s << "depthFocalScale = " << o.depthFocalScale << " (expected 0.5..2)";
  } else if (!o.depthToColor.matrix().allFinite()) {
    s << "depthToColor is not finite";
  }
  return s.str();
}

/// `value` of `key` as an integer of type T, or an InputError naming the key and `expected`.
template <typename T>
T parseInteger(const std::string& spec, const std::string& key, const std::string& value,
               const char* expected) {
  T result{};
  const char* end = value.data() + value.size();
  const auto [ptr, ec] = std::from_chars(value.data(), end, result);
  if (ec != std::errc() || ptr != end) {  // not a number, trailing characters or out of range
    throw InputError("source '" + spec + "': " + key + " = '" + value + "' (expected " + expected +
                     ")");
  }
  return result;
}

/// Sets the option of one `key=value` pair of a spec's query.
void applyKey(const std::string& spec, const std::string& key, const std::string& value,
              SyntheticSourceOptions& o) {
  if (key == "seed") {
    o.seed = parseInteger<std::uint64_t>(spec, key, value, "an integer 0..18446744073709551615");
  } else if (key == "frames") {
    o.frames = parseInteger<int>(spec, key, value, "an integer >= 1");
  } else if (key == "width" || key == "height") {
    const std::string expected = "an integer " + std::to_string(kMinImageSize) + ".." +
                                 std::to_string(kMaxImageSize) + " (pixels)";
    const int pixels = parseInteger<int>(spec, key, value, expected.c_str());
    if (key == "width") {
      o.width = pixels;
      o.focal = SyntheticSourceOptions{}.focal * pixels / kDefaultWidth;
    } else {
      o.height = pixels;
    }
  } else if (key == "noise") {
    if (value != "kinect1" && value != "none") {
      throw InputError("source '" + spec + "': noise = '" + value + "' (expected kinect1 or none)");
    }
    o.noise.enabled = value == "kinect1";
  } else {
    throw InputError("source '" + spec + "': unknown key '" + key +
                     "' (expected seed, frames, noise, width or height)");
  }
}

SourceInfo syntheticInfo(const SyntheticSourceOptions& o, std::string location) {
  o.validate();
  SourceInfo info;
  info.format = "synth";
  info.location = std::move(location);
  info.frameCount = static_cast<std::size_t>(o.frames);
  info.hasDepth = true;
  info.hasPoses = true;
  info.randomAccess = true;
  info.depthScale = 1000.0;  // depth is generated in metres; `geomr synth` stores millimetres
  info.color = CameraIntrinsics::fromFocal(o.width, o.height, o.focal, o.focal, o.width / 2.0,
                                           o.height / 2.0);
  info.depth = info.color;
  return info;
}

/// "<stem><index, 6 digits><suffix>", the numbering of 7-Scenes and `geomr condition`.
std::string numbered(const char* stem, std::size_t index, const char* suffix) {
  std::ostringstream name;
  name << stem << std::setw(6) << std::setfill('0') << index << suffix;
  return name.str();
}

SyntheticGroundTruth cloned(const SyntheticGroundTruth& t) {
  return {t.depth.clone(), t.normals.clone(), t.planeLabels.clone()};
}

}  // namespace

void SyntheticSourceOptions::validate() const {
  const std::string problem = firstProblem(*this);
  if (!problem.empty()) throw PreconditionError("SyntheticSourceOptions: " + problem);
}

SyntheticSourceOptions parseSyntheticSpec(const std::string& spec) {
  if (spec.compare(0, kScheme.size(), kScheme) != 0) {
    throw InputError("source '" + spec + "': expected synth://table[?key=value&...]");
  }
  const std::string rest = spec.substr(kScheme.size());
  const std::size_t question = rest.find('?');
  const std::string scene = rest.substr(0, question);
  if (scene != "table") {
    throw InputError("source '" + spec + "': unknown synthetic scene '" + scene +
                     "' (expected table)");
  }
  SyntheticSourceOptions options;
  if (question != std::string::npos && question + 1 < rest.size()) {
    std::set<std::string> seen;
    std::stringstream query(rest.substr(question + 1));
    std::string pair;
    while (std::getline(query, pair, '&')) {
      const std::size_t equals = pair.find('=');
      if (equals == std::string::npos || equals == 0 || equals + 1 == pair.size()) {
        throw InputError("source '" + spec + "': '" + pair + "' (expected key=value)");
      }
      const std::string key = pair.substr(0, equals);
      if (!seen.insert(key).second) {
        throw InputError("source '" + spec + "': key '" + key +
                         "' given twice (expected each key at most once)");
      }
      applyKey(spec, key, pair.substr(equals + 1), options);
    }
  }
  const std::string problem = firstProblem(options);
  if (!problem.empty()) throw InputError("source '" + spec + "': " + problem);
  return options;
}

// ---------------------------------------------------------------------------------------------
// SyntheticSource

struct SyntheticSource::Impl {
  detail::SyntheticScene scene = detail::SyntheticScene::tableScene();
  CameraIntrinsics camera;       ///< the colour camera
  CameraIntrinsics depthCamera;  ///< the camera of depth and ground truth
  bool separateDepth = false;    ///< depth camera and pose differ from colour's
  std::mutex mutex;              ///< guards the cache
  std::optional<std::size_t> cachedIndex;
  SyntheticGroundTruth cachedTruth;
};

SyntheticSource::SyntheticSource(const SyntheticSourceOptions& options, std::string location)
    : FrameSource(syntheticInfo(options, std::move(location))),
      mOptions(options),
      mImpl(std::make_unique<Impl>()) {
  mImpl->camera = mInfo.color;
  mImpl->depthCamera = CameraIntrinsics::fromFocal(
      options.width, options.height, options.focal * options.depthFocalScale,
      options.focal * options.depthFocalScale, options.width / 2.0, options.height / 2.0);
  mImpl->separateDepth =
      options.depthFocalScale != 1.0 || !options.depthToColor.matrix().isIdentity();
}

SyntheticSource::~SyntheticSource() = default;

RigidTransform SyntheticSource::pose(std::size_t index) const {
  const std::size_t frames = static_cast<std::size_t>(mOptions.frames);
  if (index >= frames) {
    throw PreconditionError("synthetic frame " + std::to_string(index) + " out of range (" +
                            std::to_string(frames) + " frames)");
  }
  const double a = frames > 1
                       ? (static_cast<double>(index) / static_cast<double>(frames - 1) - 0.5) *
                             mOptions.sweepDeg * kPi / 180.0
                       : 0.0;
  const Eigen::Vector3d eye(mOptions.distance * std::sin(a), -mOptions.cameraHeight,
                            -mOptions.distance * std::cos(a));
  return detail::lookAt(eye, detail::SyntheticScene::tableTarget());
}

SyntheticGroundTruth SyntheticSource::groundTruth(std::size_t index) const {
  const RigidTransform cameraToWorld = pose(index);
  std::lock_guard<std::mutex> lock(mImpl->mutex);
  if (mImpl->cachedIndex != index) {
    mImpl->cachedTruth =
        mImpl->scene.render(mImpl->depthCamera, cameraToWorld, mOptions.noise, mOptions.seed, index)
            .truth;
    mImpl->cachedIndex = index;
  }
  return cloned(mImpl->cachedTruth);
}

std::optional<RgbdFrame> SyntheticSource::decode(std::size_t index) {
  RgbdFrame frame;
  frame.index = index;
  frame.timestamp = static_cast<double>(index) / 30.0;
  frame.cameraToWorld = pose(index);
  detail::SyntheticView view = mImpl->scene.render(mImpl->depthCamera, *frame.cameraToWorld,
                                                   mOptions.noise, mOptions.seed, index);
  if (mImpl->separateDepth) {
    const RigidTransform colorToWorld = *frame.cameraToWorld * mOptions.depthToColor.inverse();
    view.color =
        mImpl->scene.render(mImpl->camera, colorToWorld, mOptions.noise, mOptions.seed, index)
            .color;
  }
  frame.color = std::move(view.color);
  frame.depth = std::move(view.depth);
  std::lock_guard<std::mutex> lock(mImpl->mutex);
  mImpl->cachedTruth = std::move(view.truth);
  mImpl->cachedIndex = index;
  return frame;
}

// ---------------------------------------------------------------------------------------------
// Folders of `geomr synth`

void writeSyntheticSequence(SyntheticSource& source, const std::string& folder,
                            const std::function<void(std::size_t)>& onFrame) {
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec || !fs::is_directory(folder)) {
    throw InputError("cannot create output folder '" + folder + "': " + ec.message());
  }
  {
    const CameraIntrinsics& k = source.info().color;
    std::ostringstream text;
    text.precision(17);
    text << k.fx << " 0 " << k.cx << "\n0 " << k.fy << " " << k.cy << "\n0 0 1\n";
    writeTextAtomic((fs::path(folder) / "camera-intrinsics.txt").string(), text.str());
  }
  const std::size_t frames = *source.info().frameCount;
  for (std::size_t i = 0; i < frames; ++i) {
    const RgbdFrame frame = source.read(i);
    const SyntheticGroundTruth truth = source.groundTruth(i);
    const std::string base = (fs::path(folder) / numbered("frame-", i, "")).string();
    writeImageAtomic(base + ".color.png", frame.color);
    cv::Mat mm;
    frame.depth.convertTo(mm, CV_16UC1, 1000.0);
    writeImageAtomic(base + ".depth.png", mm, false);
    std::ostringstream poseText;
    poseText.precision(17);
    const Eigen::Matrix4d m = frame.cameraToWorld->matrix();
    for (int r = 0; r < 4; ++r) {
      poseText << m(r, 0) << "\t" << m(r, 1) << "\t" << m(r, 2) << "\t" << m(r, 3) << "\n";
    }
    writeTextAtomic(base + ".pose.txt", poseText.str());
    writeImageAtomic((fs::path(folder) / numbered("normals_", i, ".exr")).string(), truth.normals);
    writeImageAtomic((fs::path(folder) / numbered("planes_", i, ".png")).string(),
                     truth.planeLabels, false);
    if (onFrame) onFrame(i + 1);
  }
}

std::optional<SyntheticGroundTruth> readSyntheticGroundTruth(const std::string& folder,
                                                             std::size_t index) {
  const fs::path normals = fs::path(folder) / numbered("normals_", index, ".exr");
  const fs::path planes = fs::path(folder) / numbered("planes_", index, ".png");
  if (!fs::exists(normals) || !fs::exists(planes)) return std::nullopt;
  SyntheticGroundTruth gt;
  gt.normals = readFloatImage(normals.string());
  if (gt.normals.type() != CV_32FC3) {
    throw InputError("'" + normals.string() + "': expected a 3-channel float EXR");
  }
  gt.planeLabels = readDepthImage16(planes.string());
  if (gt.planeLabels.size() != gt.normals.size()) {
    throw InputError("'" + planes.string() + "': size differs from '" + normals.string() + "'");
  }
  return gt;
}

}  // namespace geomr
