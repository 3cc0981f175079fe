#include "cli_common.hpp"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <utility>

#include "geomr/core/error.hpp"
#include "geomr/core/trajectory.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {

/// The intrinsics under `key` of a calibration file, for an image of `width` x `height` (the
/// source's; the file's width and height, where given, must match it).
CameraIntrinsics calibrationIntrinsics(const nlohmann::json& j, const std::string& key,
                                       const std::string& what, int width, int height) {
  if (!j.contains(key) || !j[key].is_object()) {
    throw InputError(what + ": no object '" + key + "'");
  }
  const nlohmann::json& k = j[key];
  const auto number = [&](const char* name) {
    if (!k.contains(name) || !k[name].is_number()) {
      throw InputError(what + ": '" + key + "." + name + "' is not a number");
    }
    return k[name].get<double>();
  };
  for (const auto& [name, expected] : {std::pair<const char*, int>{"width", width},
                                       std::pair<const char*, int>{"height", height}}) {
    if (k.contains(name) && !(k[name].is_number_integer() && k[name].get<int>() == expected)) {
      throw InputError(what + ": '" + key + "." + name + "' is " + k[name].dump() +
                       " (expected the source's " + std::to_string(expected) + ")");
    }
  }
  CameraIntrinsics c = CameraIntrinsics::fromFocal(width, height, number("fx"), number("fy"),
                                                   number("cx"), number("cy"));
  if (k.contains("distortion")) {
    const nlohmann::json& d = k["distortion"];
    if (!d.is_array() || d.size() != 5 ||
        !std::all_of(d.begin(), d.end(), [](const nlohmann::json& v) { return v.is_number(); })) {
      throw InputError(what + ": '" + key + ".distortion' (expected 5 numbers k1 k2 p1 p2 k3)");
    }
    for (std::size_t i = 0; i < 5; ++i) c.distortion[i] = d[i].get<double>();
  }
  c.validate(what + " " + key);
  return c;
}

/// The overrides of a `geomr calibrate` file for a source described by `info`.
SourceOverrides readCalibrationFile(const std::string& path, const SourceInfo& info) {
  const std::string what = "calibration '" + path + "'";
  std::ifstream in(path);
  if (!in) throw InputError("cannot read " + what);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(what + ": not JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object()) throw InputError(what + ": expected a JSON object");
  SourceOverrides o;
  o.colorIntrinsics =
      calibrationIntrinsics(j, "color_intrinsics", what, info.color.width, info.color.height);
  o.depthIntrinsics =
      calibrationIntrinsics(j, "depth_intrinsics", what, info.depth.width, info.depth.height);
  const nlohmann::json& rows = j.value("depth_to_color", nlohmann::json());
  Eigen::Matrix4d m;
  const auto isRow = [](const nlohmann::json& r) {
    return r.is_array() && r.size() == 4 &&
           std::all_of(r.begin(), r.end(), [](const nlohmann::json& v) { return v.is_number(); });
  };
  if (!rows.is_array() || rows.size() != 4 || !std::all_of(rows.begin(), rows.end(), isRow)) {
    throw InputError(what + ": 'depth_to_color' (expected 4 rows of 4 numbers)");
  }
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = rows[r][c].get<double>();
  }
  o.depthToColor = RigidTransform::fromMatrix(m, what + " depth_to_color");
  return o;
}

}  // namespace

void SourceArgs::addTo(CLI::App& command) {
  command
      .add_option("SOURCE", spec,
                  "Dataset folder (7-Scenes, TUM, Redwood, colour-only), single frame, "
                  "recording.oni, openni2://[uri] or synth://table[?key=value&...]")
      ->required();
  command.add_option("--intrinsics", colorIntrinsicsFile,
                     "Colour (and registered depth) intrinsics: 3x3 text or Open3D JSON");
  command.add_option("--depth-intrinsics", depthIntrinsicsFile,
                     "Depth camera intrinsics when depth is not registered to colour");
  command.add_option("--extrinsics", extrinsicsFile, "Depth-to-colour 4x4 rigid transform (text)");
  command.add_option(
      "--calibration", calibrationFile,
      "Depth and colour intrinsics and depth-to-colour transform from `geomr "
      "calibrate` (JSON); --intrinsics, --depth-intrinsics, --extrinsics override it");
  command.add_option("--trajectory", trajectoryFile,
                     "TUM trajectory (t tx ty tz qx qy qz qw, the depth camera's camera-to-world, "
                     "as `geomr track` writes) supplying the poses: frames are matched by "
                     "timestamp, or by frame number for sources without timestamps, within 0.02");
  command.add_option("--depth-scale", depthScale, "Stored depth units per metre (e.g. 1000, 5000)");
  command.add_flag("--skip-bad-frames", skipBadFrames,
                   "Skip unreadable frames with a warning instead of stopping");
}

std::unique_ptr<FrameSource> SourceArgs::open() const {
  // Intrinsics text files carry no image size: open once to learn it, then apply.
  std::unique_ptr<FrameSource> source = openSource(spec);
  const SourceInfo& info = source->info();
  SourceOverrides o;
  if (!calibrationFile.empty()) {
    if (!info.hasDepth) {
      throw InputError("source '" + spec + "' has no depth for calibration '" + calibrationFile +
                       "'");
    }
    o = readCalibrationFile(calibrationFile, info);
  }
  if (!colorIntrinsicsFile.empty()) {
    o.colorIntrinsics =
        readIntrinsicsFile(colorIntrinsicsFile, info.color.width, info.color.height);
    if (depthIntrinsicsFile.empty() && calibrationFile.empty() &&
        info.depthToColor.matrix().isIdentity()) {
      o.depthIntrinsics = o.colorIntrinsics;  // registered sources share one camera
    }
  }
  if (!depthIntrinsicsFile.empty()) {
    o.depthIntrinsics =
        readIntrinsicsFile(depthIntrinsicsFile, info.depth.width, info.depth.height);
  }
  if (!extrinsicsFile.empty()) o.depthToColor = readTransformFile(extrinsicsFile);
  o.depthScale = depthScale;
  if (!trajectoryFile.empty()) {
    o.trajectory = readTumTrajectory(trajectoryFile);
    o.trajectoryName = trajectoryFile;
  }
  source->applyOverrides(o);
  return source;
}

void ResponseArgs::addTo(CLI::App& command) {
  command
      .add_option("--response", curve,
                  "Camera response that linearises the camera image and maps the composite back "
                  "(docs/design.md section 7): srgb (standard camera) | srgb+knee (highlight "
                  "expansion) | reinhard; replaces the scene file's camera: {response} (default "
                  "srgb)")
      ->check(CLI::IsMember({"srgb", "srgb+knee", "reinhard"}));
  command
      .add_option("--camera-exposure", cameraExposure,
                  "Camera exposure e (radiance = f^-1(c) / e); replaces camera: {camera_exposure} "
                  "(default 1)")
      ->check(inRange(1e-3, 1e3));
  command
      .add_option("--white", white,
                  "reinhard: e x radiance of a saturated pixel; replaces camera: {white} "
                  "(default 8)")
      ->check(inRange(1.0, 1e3));
}

CameraResponse ResponseArgs::applyTo(CameraResponse response) const {
  if (!curve.empty()) response.curve = *parseResponseCurve(curve);  // checked by IsMember
  if (cameraExposure) response.exposure = *cameraExposure;
  if (white) response.white = *white;
  return response;
}

void parseFrameRange(const std::string& text, ReadOptions& options) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) {
    throw InputError("frame range '" + text + "': expected A:B (half-open, 0-based)");
  }
  auto parse = [&](const std::string& part) -> std::optional<std::size_t> {
    if (part.empty()) return std::nullopt;
    std::size_t used = 0;
    long long v = -1;
    try {
      v = std::stoll(part, &used);
    } catch (const std::exception&) {
    }
    if (used != part.size() || v < 0) {
      throw InputError("frame range '" + text + "': '" + part + "' is not a frame index >= 0");
    }
    return static_cast<std::size_t>(v);
  };
  options.first = parse(text.substr(0, colon)).value_or(0);
  options.last = parse(text.substr(colon + 1));
  if (options.last && *options.last < options.first) {
    throw InputError("frame range '" + text + "': end before start");
  }
}

std::optional<std::size_t> framesToRead(const SourceInfo& info, const ReadOptions& read) {
  if (!info.frameCount) return std::nullopt;
  const std::size_t end = std::min(read.last.value_or(*info.frameCount), *info.frameCount);
  return end > read.first ? end - read.first : 0;
}

nlohmann::json toJson(const CameraIntrinsics& k) {
  nlohmann::json j = {{"width", k.width}, {"height", k.height}, {"fx", k.fx},
                      {"fy", k.fy},       {"cx", k.cx},         {"cy", k.cy}};
  if (k.hasDistortion()) j["distortion"] = k.distortion;
  return j;
}

nlohmann::json toJson(const ConditioningTimings& t) {
  return {{"map", t.mapMs},   {"crop", t.cropMs},     {"refine", t.refineMs},
          {"fill", t.fillMs}, {"filter", t.filterMs}, {"total", t.totalMs}};
}

nlohmann::json toJson(const cv::Rect& r) { return {r.x, r.y, r.width, r.height}; }

nlohmann::json toJson(const CameraResponse& r) {
  return {{"response", toString(r.curve)},
          {"camera_exposure", r.exposure},
          {"white", r.white},
          {"knee", r.knee}};
}

nlohmann::json toJson(const SourceInfo& info) {
  nlohmann::json j;
  j["format"] = info.format;
  j["location"] = info.location;
  j["frames"] = info.frameCount ? nlohmann::json(*info.frameCount) : nlohmann::json(nullptr);
  j["color"] = toJson(info.color);
  j["depth"] = info.hasDepth ? toJson(info.depth) : nlohmann::json(nullptr);
  j["depth_scale"] = info.hasDepth ? nlohmann::json(info.depthScale) : nlohmann::json(nullptr);
  const Eigen::Matrix4d m = info.depthToColor.matrix();
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  j["depth_to_color"] = rows;
  j["has_poses"] = info.hasPoses;
  j["has_timestamps"] = info.hasTimestamps;
  j["random_access"] = info.randomAccess;
  j["intrinsics_from_file"] = info.intrinsicsFromFile;
  return j;
}

std::string bundledDataDir() {
  if (const char* env = std::getenv("GEOMR_DATA_DIR"); env && *env) return env;
  return GEOMR_DATA_DIR;
}

cv::Mat readPanoramaFile(const std::string& path, bool quiet) {
  PanoramaReadStats stats;
  cv::Mat panorama = readPanorama(path, &stats);
  if (stats.negativeClamped > 0 && !quiet) {
    std::cerr << "warning: panorama '" << path << "': " << stats.negativeClamped
              << " negative values clamped to 0\n";
  }
  return panorama;
}

}  // namespace geomr::cli
