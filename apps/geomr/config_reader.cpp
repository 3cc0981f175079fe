#include "config_reader.hpp"

#include <cmath>
#include <filesystem>

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;

/// Runs `validate` and turns its PreconditionError into an InputError at `m`'s line.
template <typename Validate>
void validateAt(const YamlMap& m, Validate validate) {
  try {
    validate();
  } catch (const PreconditionError& e) {
    m.fail(m.self(), m.what() + ": " + e.what());
  }
}

/// Reads `key` as one of `names` into `out` (the value at the same position of `values`).
template <typename T, std::size_t N>
void readChoice(YamlMap& m, const char* key, const char* const (&names)[N], const T (&values)[N],
                T& out) {
  std::string list;
  for (std::size_t i = 0; i < N; ++i)
    list += (i ? (i + 1 == N ? " or " : ", ") : "") + std::string(names[i]);
  std::string name;
  if (!m.read(key, name, list.c_str())) return;
  for (std::size_t i = 0; i < N; ++i) {
    if (name == names[i]) {
      out = values[i];
      return;
    }
  }
  m.fail(m.node(key), m.what() + "." + key + ": '" + name + "' (expected " + list + ")");
}

}  // namespace

YAML::Node loadYamlFile(const std::string& path, const std::string& kind) {
  if (!fs::exists(path)) throw InputError(kind + " '" + path + "' does not exist");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::ParserException& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML (" + e.msg +
                     ")");
  } catch (const YAML::Exception& e) {
    throw InputError(kind + " '" + path + "' cannot be read: " + e.what());
  }
}

YamlMap::YamlMap(const YAML::Node& node, std::string file, std::string what)
    : mNode(node), mFile(std::move(file)), mWhat(std::move(what)) {
  if (!node.IsMap()) fail(node, mWhat + " must be a mapping");
}

void YamlMap::fail(const YAML::Node& at, const std::string& message) const {
  throw InputError(mFile + ":" + std::to_string(at.Mark().line + 1) + ": " + message);
}

bool YamlMap::has(const char* key) {
  mKnown.insert(key);
  return static_cast<bool>(mNode[key]);
}

YAML::Node YamlMap::node(const char* key) {
  mKnown.insert(key);
  return mNode[key];
}

YamlMap YamlMap::child(const char* key) { return YamlMap(node(key), mFile, mWhat + "." + key); }

bool YamlMap::number(const char* key, float& out, float lo, float hi) {
  if (!read(key, out, "a number")) return false;
  if (!std::isfinite(out) || out < lo || out > hi) {
    fail(mNode[key], mWhat + "." + key + " = " + std::to_string(out) + ": expected a value in [" +
                         std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  return true;
}

bool YamlMap::vec3(const char* key, Eigen::Vector3f& out) {
  std::vector<float> v;
  if (!read(key, v, "a list of 3 numbers")) return false;
  if (v.size() != 3) fail(mNode[key], mWhat + "." + key + ": expected a list of 3 numbers");
  out = Eigen::Vector3f(v[0], v[1], v[2]);
  if (!out.allFinite()) fail(mNode[key], mWhat + "." + key + ": values must be finite");
  return true;
}

bool YamlMap::vec2(const char* key, Eigen::Vector2f& out) {
  std::vector<float> v;
  if (!read(key, v, "a list of 2 numbers")) return false;
  if (v.size() != 2) fail(mNode[key], mWhat + "." + key + ": expected a list of 2 numbers");
  out = Eigen::Vector2f(v[0], v[1]);
  return true;
}

void YamlMap::finish() const {
  for (const auto& kv : mNode) {
    // YAML allows any node as a key ("{a: 1}: 2", "[1, 2]: 3", "~: 4"); GeoMR's keys are names.
    if (!kv.first.IsScalar()) {
      fail(kv.first, mWhat + ": a key must be a name, not a list, a mapping or empty");
    }
    const std::string key = kv.first.Scalar();
    if (!mKnown.count(key)) fail(kv.first, mWhat + ": unknown key '" + key + "'");
  }
}

void readConditioning(YamlMap& m, DepthConditionerOptions& o) {
  m.read("map_to_color", o.mapToColor, "true or false");
  m.read("undistort", o.undistort, "true or false");
  if (m.has("crop")) {
    YamlMap crop = m.child("crop");
    crop.read("enabled", o.crop, "true or false");
    crop.read("coverage", o.cropCoverage, "a number");
    std::vector<int> rect;
    if (crop.read("rect", rect, "[x, y, width, height] in colour pixels")) {
      if (rect.size() != 4) {
        crop.fail(crop.node("rect"), crop.what() + ".rect: expected [x, y, width, height]");
      }
      o.cropRect = cv::Rect(rect[0], rect[1], rect[2], rect[3]);
    }
    crop.finish();
  }
  if (m.has("refine")) {
    YamlMap refine = m.child("refine");
    refine.read("enabled", o.refineEdges, "true or false");
    refine.read("radius", o.refinement.radius, "an integer (pixels)");
    refine.read("max_gap", o.refinement.maxGap, "an integer (pixels)");
    refine.read("min_gradient", o.refinement.minGradient, "a number");
    validateAt(refine, [&] { o.refinement.validate(); });
    refine.finish();
  }
  if (m.has("holes")) {
    YamlMap holes = m.child("holes");
    holes.read("enabled", o.fillHoles, "true or false");
    holes.read("max_area", o.holes.maxHoleArea, "an integer (pixels)");
    holes.read("radius", o.holes.radius, "an integer (pixels)");
    holes.read("color_sigma", o.holes.colorSigma, "a number");
    validateAt(holes, [&] { o.holes.validate(); });
    holes.finish();
  }
  if (m.has("filter")) {
    YamlMap filter = m.child("filter");
    filter.read("enabled", o.smooth, "true or false");
    filter.read("radius", o.filter.radius, "an integer (pixels)");
    filter.read("eps", o.filter.eps, "a number");
    filter.read("subsample", o.filter.subsample, "an integer");
    const char* const guides[] = {"depth", "color"};
    const FilterGuide guideValues[] = {FilterGuide::Depth, FilterGuide::Color};
    readChoice(filter, "guide", guides, guideValues, o.guide);
    validateAt(filter, [&] { o.filter.validate(); });
    filter.finish();
  }
  validateAt(m, [&] { o.validate(); });
  m.finish();
}

void readNormals(YamlMap& m, PlaneBlendedNormalsOptions& o) {
  NormalEstimationOptions& n = o.normals;
  const char* const methods[] = {"central_difference", "least_squares"};
  const NormalMethod methodValues[] = {NormalMethod::CentralDifference, NormalMethod::LeastSquares};
  readChoice(m, "method", methods, methodValues, n.method);
  m.read("radius", n.radius, "an integer (pixels)");
  m.read("smoothing", n.smoothing, "an integer (pixels)");
  m.read("jump_base", n.jumpBase, "a number (metres)");
  m.read("jump_per_metre", n.jumpPerMetre, "a number (metres per metre)");
  validateAt(m, [&] { n.validate(); });
  if (m.has("planes")) {
    YamlMap planes = m.child("planes");
    planes.read("detect_every", o.planes.detectEvery, "an integer (frames)");
    long long minInliers = static_cast<long long>(o.planes.detection.minInliers);
    long long maxPlanes = static_cast<long long>(o.planes.detection.maxPlanes);
    if (planes.read("min_inliers", minInliers, "an integer (pixels)") && minInliers < 1) {
      planes.fail(planes.node("min_inliers"), planes.what() + ".min_inliers: must be >= 1");
    }
    if (planes.read("max_planes", maxPlanes, "an integer") && maxPlanes < 1) {
      planes.fail(planes.node("max_planes"), planes.what() + ".max_planes: must be >= 1");
    }
    o.planes.detection.minInliers = static_cast<std::size_t>(minInliers);
    o.planes.detection.maxPlanes = static_cast<std::size_t>(maxPlanes);
    validateAt(planes, [&] { o.planes.validate(); });
    planes.finish();
  }
  if (m.has("blending")) {
    YamlMap blending = m.child("blending");
    const char* const modes[] = {"angle_weighted", "rnm", "none"};
    const BlendMode modeValues[] = {BlendMode::AngleWeighted, BlendMode::Rnm, BlendMode::None};
    readChoice(blending, "mode", modes, modeValues, o.blending.mode);
    blending.read("exponent", o.blending.exponent, "a number");
    blending.read("rnm_radius", o.blending.rnmRadius, "an integer (pixels)");
    blending.read("snap_near_edges", o.blending.snapNearEdges, "an integer (pixels, -1: auto)");
    validateAt(blending, [&] { o.blending.validate(); });
    blending.finish();
  }
  m.finish();
}

DepthConditionerOptions readConditionConfig(const std::string& path) {
  DepthConditionerOptions o;
  if (path.empty()) return o;
  YamlMap root(loadYamlFile(path, "config file"), path, "conditioning");
  readConditioning(root, o);
  return o;
}

}  // namespace geomr::cli
