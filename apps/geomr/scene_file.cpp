// YAML scene files (yaml-cpp): every key is known, every value checked, errors carry the line.

#include "scene_file.hpp"

#include <cmath>
#include <filesystem>
#include <set>

#include <yaml-cpp/yaml.h>

#include "geomr/core/error.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
constexpr float kDegree = 3.14159265358979f / 180.0f;

/// A YAML mapping whose keys must all be read; finish() rejects the rest.
class Map {
 public:
  Map(const YAML::Node& node, std::string file, std::string what)
      : mNode(node), mFile(std::move(file)), mWhat(std::move(what)) {
    if (!node.IsMap()) fail(node, mWhat + " must be a mapping");
  }
  [[noreturn]] void fail(const YAML::Node& at, const std::string& message) const {
    throw InputError(mFile + ":" + std::to_string(at.Mark().line + 1) + ": " + message);
  }
  bool has(const char* key) {
    mKnown.insert(key);
    return static_cast<bool>(mNode[key]);
  }
  YAML::Node node(const char* key) {
    mKnown.insert(key);
    return mNode[key];
  }
  template <typename T>
  bool read(const char* key, T& out, const char* expected) {
    if (!has(key)) return false;
    const YAML::Node n = mNode[key];
    try {
      out = n.as<T>();
    } catch (const YAML::Exception&) {
      fail(n, mWhat + "." + key + ": expected " + expected);
    }
    return true;
  }
  bool number(const char* key, float& out, float lo, float hi) {
    if (!read(key, out, "a number")) return false;
    if (!std::isfinite(out) || out < lo || out > hi) {
      fail(mNode[key], mWhat + "." + key + " = " + std::to_string(out) + ": expected a value in [" +
                           std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    return true;
  }
  bool vec3(const char* key, Eigen::Vector3f& out) {
    std::vector<float> v;
    if (!read(key, v, "a list of 3 numbers")) return false;
    if (v.size() != 3) fail(mNode[key], mWhat + "." + key + ": expected a list of 3 numbers");
    out = Eigen::Vector3f(v[0], v[1], v[2]);
    if (!out.allFinite()) fail(mNode[key], mWhat + "." + key + ": values must be finite");
    return true;
  }
  bool vec2(const char* key, Eigen::Vector2f& out) {
    std::vector<float> v;
    if (!read(key, v, "a list of 2 numbers")) return false;
    if (v.size() != 2) fail(mNode[key], mWhat + "." + key + ": expected a list of 2 numbers");
    out = Eigen::Vector2f(v[0], v[1]);
    return true;
  }
  void finish() const {
    for (const auto& kv : mNode) {
      const std::string key = kv.first.as<std::string>();
      if (!mKnown.count(key)) fail(kv.first, mWhat + ": unknown key '" + key + "'");
    }
  }
  const YAML::Node& self() const { return mNode; }
  const std::string& file() const { return mFile; }
  const std::string& what() const { return mWhat; }

 private:
  YAML::Node mNode;
  std::string mFile, mWhat;
  std::set<std::string> mKnown;
};

void readMaterial(Map& m, Material& mat) {
  m.vec3("base_color", mat.baseColor);
  if (mat.baseColor.minCoeff() < 0.0f || mat.baseColor.maxCoeff() > 1.0f) {
    m.fail(m.node("base_color"), m.what() + ".base_color: values must be in [0, 1]");
  }
  m.number("roughness", mat.roughness, 0.0f, 1.0f);
  m.number("reflectance", mat.reflectance, 0.0f, 1.0f);
  m.number("metalness", mat.metalness, 0.0f, 1.0f);
  if (m.read("base_color_map", mat.baseColorMap, "a file path")) {
    fs::path p(mat.baseColorMap);
    if (p.is_relative()) mat.baseColorMap = (fs::path(m.file()).parent_path() / p).string();
    if (!fs::exists(mat.baseColorMap)) {
      m.fail(m.node("base_color_map"), "texture file '" + mat.baseColorMap + "' does not exist");
    }
  }
  m.vec2("tiling", mat.tiling);
  m.vec2("offset", mat.offset);
}

void readRealMaterial(Map& m, RealMaterial& rm) {
  readMaterial(m, rm.material);
  std::string mode;
  if (m.read("mode", mode, "shadow_only or relight")) {
    if (mode != "shadow_only" && mode != "relight") {
      m.fail(m.node("mode"), m.what() + ".mode: '" + mode + "' (expected shadow_only or relight)");
    }
    rm.relight = mode == "relight";
  }
}

Eigen::Matrix3f eulerXyzDegrees(const Eigen::Vector3f& deg) {
  return (Eigen::AngleAxisf(deg.z() * kDegree, Eigen::Vector3f::UnitZ()) *
          Eigen::AngleAxisf(deg.y() * kDegree, Eigen::Vector3f::UnitY()) *
          Eigen::AngleAxisf(deg.x() * kDegree, Eigen::Vector3f::UnitX()))
      .toRotationMatrix();
}

SceneObject readObject(Map& m) {
  SceneObject o;
  m.read("name", o.name, "a string");
  std::string mesh;
  if (!m.read("mesh", mesh, "a primitive name or a file path")) {
    m.fail(m.self(), m.what() + ": 'mesh' is required (sphere, box, plane, torus or a file)");
  }
  float radius = 0.1f, major = 0.1f, minor = 0.03f;
  Eigen::Vector3f size(0.2f, 0.2f, 0.2f);
  const bool hasRadius = m.number("radius", radius, 1e-4f, 1e3f);
  const bool hasSize = m.vec3("size", size);
  const bool hasMajor = m.number("major_radius", major, 1e-4f, 1e3f);
  const bool hasMinor = m.number("minor_radius", minor, 1e-4f, 1e3f);
  auto unused = [&](bool present, const char* key) {
    if (present) m.fail(m.node(key), m.what() + "." + key + ": not a parameter of '" + mesh + "'");
  };
  try {
    if (mesh == "sphere") {
      unused(hasSize, "size"), unused(hasMajor, "major_radius"), unused(hasMinor, "minor_radius");
      o.mesh = std::make_shared<Mesh>(makeSphere(radius));
    } else if (mesh == "box") {
      unused(hasRadius, "radius"), unused(hasMajor, "major_radius"),
          unused(hasMinor, "minor_radius");
      o.mesh = std::make_shared<Mesh>(makeBox(size));
    } else if (mesh == "plane") {
      unused(hasRadius, "radius"), unused(hasMajor, "major_radius"),
          unused(hasMinor, "minor_radius");
      o.mesh = std::make_shared<Mesh>(makePlane({size.x(), size.z()}));
    } else if (mesh == "torus") {
      unused(hasRadius, "radius"), unused(hasSize, "size");
      if (!(major > minor))
        m.fail(m.node("major_radius"), "torus: major_radius must exceed minor_radius");
      o.mesh = std::make_shared<Mesh>(makeTorus(major, minor));
    } else {
      unused(hasRadius, "radius"), unused(hasSize, "size"), unused(hasMajor, "major_radius"),
          unused(hasMinor, "minor_radius");
      fs::path p(mesh);
      if (p.is_relative()) p = fs::path(m.file()).parent_path() / p;
      try {
        o.mesh = std::make_shared<Mesh>(loadMesh(p.string()));
      } catch (const InputError& e) {
        m.fail(m.node("mesh"), e.what());
      }
    }
  } catch (const PreconditionError& e) {
    m.fail(m.node("mesh"), e.what());
  }
  Eigen::Vector3f position = Eigen::Vector3f::Zero(), rotation = Eigen::Vector3f::Zero();
  m.vec3("position", position);
  m.vec3("rotation", rotation);  // degrees, applied x, then y, then z
  Eigen::Vector3f scale = Eigen::Vector3f::Ones();
  if (m.has("scale")) {
    const YAML::Node s = m.node("scale");
    if (s.IsScalar()) {
      float v = 1.0f;
      m.read("scale", v, "a number or a list of 3 numbers");
      scale.setConstant(v);
    } else {
      m.vec3("scale", scale);
    }
    if (!(scale.minCoeff() > 0.0f)) m.fail(s, m.what() + ".scale: must be > 0");
  }
  o.objectToWorld.topLeftCorner<3, 3>() = eulerXyzDegrees(rotation) * scale.asDiagonal();
  o.objectToWorld.block<3, 1>(0, 3) = position;
  if (m.has("material")) {
    Map mm(m.node("material"), m.file(), m.what() + ".material");
    readMaterial(mm, o.material);
    mm.finish();
  }
  m.read("casts_shadows", o.castsShadows, "true or false");
  m.finish();
  return o;
}

Light readLight(Map& m, bool& estimated) {
  Light l;
  std::string type;
  if (!m.read("type", type, "a light type")) m.fail(m.self(), m.what() + ": 'type' is required");
  estimated = type == "estimated";
  if (type == "directional" || type == "estimated") {
    l.type = Light::Type::Directional;
  } else if (type == "point") {
    l.type = Light::Type::Point;
  } else if (type == "spot") {
    l.type = Light::Type::Spot;
  } else if (type == "area") {
    l.type = Light::Type::Area;
    l.shadows = false;
  } else {
    m.fail(m.node("type"), m.what() + ".type: '" + type +
                               "' (expected directional, point, spot, area or estimated)");
  }
  m.vec3("color", l.color);
  m.number("intensity", l.intensity, 0.0f, 1e6f);
  if (m.vec3("direction", l.direction) && !(l.direction.norm() > 0.0f)) {
    m.fail(m.node("direction"), m.what() + ".direction: must be non-zero");
  }
  m.vec3("position", l.position);
  m.number("range", l.range, 1e-3f, 1e4f);
  float inner = l.innerAngle / kDegree, outer = l.outerAngle / kDegree;
  m.number("inner_angle", inner, 0.0f, 89.0f);  // degrees (half-angles)
  m.number("outer_angle", outer, 0.0f, 89.0f);
  l.innerAngle = inner * kDegree;
  l.outerAngle = outer * kDegree;
  m.read("shadows", l.shadows, "true or false");
  if (m.vec2("size", l.size) && !(l.size.minCoeff() > 0.0f)) {
    m.fail(m.node("size"), m.what() + ".size: must be > 0");
  }
  if (l.type == Light::Type::Area && l.shadows) {
    m.fail(m.node("shadows"), m.what() + ": area lights cast no shadows");
  }
  if (l.type == Light::Type::Spot && !(l.innerAngle < l.outerAngle)) {
    m.fail(m.self(), m.what() + ": inner_angle must be smaller than outer_angle");
  }
  m.finish();
  return l;
}

}  // namespace

SceneFile readSceneFile(const std::string& path) {
  if (!fs::exists(path)) throw InputError("scene file '" + path + "' does not exist");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::ParserException& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML (" + e.msg +
                     ")");
  } catch (const YAML::Exception& e) {
    throw InputError("scene file '" + path + "' cannot be read: " + e.what());
  }
  SceneFile out;
  out.path = path;
  out.scene.environment.source = Environment::Source::CameraImage;
  Map m(root, path, "scene");
  if (m.read("source", out.source, "a source string")) {
    fs::path p(out.source);
    const fs::path besideScene = fs::path(path).parent_path() / p;
    if (p.is_relative() && out.source.find("://") == std::string::npos && fs::exists(besideScene)) {
      out.source = besideScene.string();
    }
  }
  if (m.has("frames")) {
    std::vector<long long> f;
    m.read("frames", f, "[first, last] (half-open frame range)");
    if (f.size() != 2 || f[0] < 0 || f[1] < f[0]) {
      m.fail(m.node("frames"), "scene.frames: expected [first, last] with 0 <= first <= last");
    }
    out.firstFrame = static_cast<std::size_t>(f[0]);
    out.lastFrame = static_cast<std::size_t>(f[1]);
  }
  if (m.has("objects")) {
    const YAML::Node list = m.node("objects");
    if (!list.IsSequence()) m.fail(list, "scene.objects: expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      Map om(list[i], path, "objects[" + std::to_string(i) + "]");
      out.scene.objects.push_back(readObject(om));
    }
    if (out.scene.objects.size() > static_cast<std::size_t>(kMaxVirtualObjects)) {
      m.fail(list, "scene.objects: at most 192 objects");
    }
  }
  if (m.has("real_surfaces")) {
    Map rm(m.node("real_surfaces"), path, "real_surfaces");
    if (rm.has("default")) {
      Map dm(rm.node("default"), path, "real_surfaces.default");
      readRealMaterial(dm, out.scene.realMaterials[0]);
      dm.finish();
    }
    if (rm.has("regions")) {
      const YAML::Node list = rm.node("regions");
      if (!list.IsSequence()) rm.fail(list, "real_surfaces.regions: expected a list");
      for (std::size_t i = 0; i < list.size(); ++i) {
        Map r(list[i], path, "real_surfaces.regions[" + std::to_string(i) + "]");
        SceneRegion region;
        std::vector<int> rect;
        if (!r.read("rect", rect, "[x, y, width, height] in output pixels") || rect.size() != 4 ||
            rect[2] <= 0 || rect[3] <= 0) {
          r.fail(list[i], r.what() + ": 'rect: [x, y, width, height]' (pixels) is required");
        }
        region.rect = cv::Rect(rect[0], rect[1], rect[2], rect[3]);
        region.material = out.scene.realMaterials[0];
        readRealMaterial(r, region.material);
        r.finish();
        out.regions.push_back(region);
      }
      if (out.regions.size() + 1 > static_cast<std::size_t>(kMaxRealRegions)) {
        rm.fail(list, "real_surfaces.regions: at most 62 regions");
      }
    }
    rm.finish();
  }
  if (m.has("lights")) {
    const YAML::Node list = m.node("lights");
    if (!list.IsSequence()) m.fail(list, "scene.lights: expected a list");
    if (list.size() > 8) m.fail(list, "scene.lights: at most 8 lights");
    for (std::size_t i = 0; i < list.size(); ++i) {
      Map lm(list[i], path, "lights[" + std::to_string(i) + "]");
      bool estimated = false;
      out.scene.lights.push_back(readLight(lm, estimated));
      if (estimated) out.estimatedLights.push_back(i);
    }
  }
  if (m.has("environment")) {
    Map em(m.node("environment"), path, "environment");
    std::string type = "camera";
    em.read("type", type, "camera, constant, estimated or none");
    Environment& env = out.scene.environment;
    if (type == "camera") {
      env.source = Environment::Source::CameraImage;
    } else if (type == "estimated") {
      // Until the first estimate exists the camera image lights the scene.
      env.source = Environment::Source::CameraImage;
      SceneFile::EstimatedEnvironment est;
      std::string method = toString(est.method);
      if (em.read("method", method, "single, lut, stitch or stitch+lut")) {
        try {
          est.method = parseEnvironmentMethod(method);
        } catch (const InputError& e) {
          em.fail(em.node("method"), std::string("environment.method: ") + e.what());
        }
      }
      std::string backend = toString(est.backend);
      if (em.read("backend", backend, "cpu or gl")) {
        try {
          est.backend = parseEnvironmentBackend(backend);
        } catch (const InputError& e) {
          em.fail(em.node("backend"), std::string("environment.backend: ") + e.what());
        }
      }
      float size = static_cast<float>(est.faceSize), every = static_cast<float>(est.every);
      em.number("size", size, 8.0f, 512.0f);
      em.number("every", every, 1.0f, 1e6f);
      est.faceSize = 1 << static_cast<int>(std::lround(std::log2(size)));
      if (est.faceSize != static_cast<int>(size)) {
        em.fail(em.node("size"), "environment.size: expected a power of two");
      }
      est.every = static_cast<int>(every);
      out.estimatedEnvironment = est;
    } else if (type == "constant" || type == "none") {
      env.source = Environment::Source::Constant;
      env.radiance.setZero();
    } else {
      em.fail(em.node("type"),
              "environment.type: '" + type + "' (expected camera, constant, estimated or none)");
    }
    if (em.vec3("radiance", env.radiance) && type != "constant") {
      em.fail(em.node("radiance"), "environment.radiance: only for type constant");
    }
    em.number("intensity", env.intensity, 0.0f, 1e4f);
    em.finish();
  }
  if (m.has("manipulations")) {
    const YAML::Node list = m.node("manipulations");
    if (!list.IsSequence()) m.fail(list, "scene.manipulations: expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      Map mm(list[i], path, "manipulations[" + std::to_string(i) + "]");
      Manipulation manip;
      std::string shape = "bump";
      mm.read("shape", shape, "bump, dent or rock");
      if (shape == "bump")
        manip.field.shape = HeightfieldShape::Bump;
      else if (shape == "dent")
        manip.field.shape = HeightfieldShape::Dent;
      else if (shape == "rock")
        manip.field.shape = HeightfieldShape::Rock;
      else
        mm.fail(mm.node("shape"),
                mm.what() + ".shape: '" + shape + "' (expected bump, dent or rock)");
      if (!mm.vec3("position", manip.field.centre)) {
        mm.fail(list[i], mm.what() + ": 'position' (world frame, on the real plane) is required");
      }
      if (mm.vec3("normal", manip.field.up)) {
        if (!(manip.field.up.norm() > 0.0f)) mm.fail(mm.node("normal"), "normal must be non-zero");
        manip.field.up.normalize();
      }
      mm.number("radius", manip.field.radius, 1e-3f, 10.0f);
      mm.number("height", manip.field.height, 1e-4f, 10.0f);
      mm.finish();
      out.scene.manipulations.push_back(manip);
    }
  }
  if (m.has("render")) {
    Map rm(m.node("render"), path, "render");
    RenderOptions& o = out.options;
    if (rm.has("exposure")) {
      const YAML::Node e = rm.node("exposure");
      if (e.IsScalar() && e.as<std::string>() == "auto") {
        o.exposure.automatic = true;
      } else {
        rm.number("exposure", o.exposure.fixedExposure, 1e-3f, 1e3f);
      }
    }
    rm.read("fxaa", o.fxaa, "true or false");
    int size = o.shadowMapSize, pcf = o.pcfRadius;
    if (rm.read("shadow_map_size", size, "an integer") && (size < 64 || size > 8192)) {
      rm.fail(rm.node("shadow_map_size"), "render.shadow_map_size: expected 64..8192");
    }
    if (rm.read("pcf_radius", pcf, "an integer") && (pcf < 0 || pcf > 4)) {
      rm.fail(rm.node("pcf_radius"), "render.pcf_radius: expected 0..4");
    }
    o.shadowMapSize = size;
    o.pcfRadius = pcf;
    rm.number("soft_edge", o.softEdge, 1e-4f, 1.0f);
    std::string diffuse = "burley";
    if (rm.read("diffuse", diffuse, "burley or lambert")) {
      if (diffuse != "burley" && diffuse != "lambert") {
        rm.fail(rm.node("diffuse"), "render.diffuse: expected burley or lambert");
      }
      o.burleyDiffuse = diffuse == "burley";
    }
    rm.finish();
  }
  m.finish();
  return out;
}

}  // namespace geomr::cli
