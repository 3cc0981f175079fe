// YAML scene files (yaml-cpp): every key is known, every value checked, errors carry the line.

#include "scene_file.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "config_reader.hpp"
#include "geomr/core/error.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
constexpr float kDegree = 3.14159265358979f / 180.0f;

void readMaterial(YamlMap& m, Material& mat) {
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

void readRealMaterial(YamlMap& m, RealMaterial& rm) {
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

SceneObject readObject(YamlMap& m) {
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
    YamlMap mm(m.node("material"), m.file(), m.what() + ".material");
    readMaterial(mm, o.material);
    mm.finish();
  }
  m.read("casts_shadows", o.castsShadows, "true or false");
  m.finish();
  return o;
}

Light readLight(YamlMap& m, bool& estimated) {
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

/// A top-level section of the scene file, named by its key in messages.
YamlMap section(YamlMap& m, const char* key) { return YamlMap(m.node(key), m.file(), key); }

/// `source:` (beside the scene file when relative and there) and `frames: [first, last]`.
void readSourceAndFrames(YamlMap& m, SceneFile& out) {
  if (m.read("source", out.source, "a source string")) {
    fs::path p(out.source);
    const fs::path besideScene = fs::path(out.path).parent_path() / p;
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
  if (m.read("poses", out.poses, "given or estimate") && out.poses != "given" &&
      out.poses != "estimate") {
    m.fail(m.node("poses"), "scene.poses: '" + out.poses + "': expected given or estimate");
  }
}

void readObjects(YamlMap& m, RenderScene& scene) {
  const YAML::Node list = m.node("objects");
  if (!list.IsSequence()) m.fail(list, "scene.objects: expected a list");
  for (std::size_t i = 0; i < list.size(); ++i) {
    YamlMap om(list[i], m.file(), "objects[" + std::to_string(i) + "]");
    scene.objects.push_back(readObject(om));
  }
  if (scene.objects.size() > static_cast<std::size_t>(kMaxVirtualObjects)) {
    m.fail(list, "scene.objects: at most 192 objects");
  }
}

/// `plane: ground | largest | N` of a real-surface region.
PlaneSelector readPlaneSelector(YamlMap& r) {
  std::string text;
  r.read("plane", text, "ground, largest or a plane rank");
  PlaneSelector s;
  if (text == "ground") {
    s.kind = PlaneSelector::Kind::Ground;
  } else if (text == "largest") {
    s.kind = PlaneSelector::Kind::Largest;
  } else {
    char* end = nullptr;
    const long rank = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || rank < 0 || rank > 15) {
      r.fail(r.node("plane"), r.what() + ".plane: '" + text +
                                  "' (expected ground, largest or a rank 0..15, 0 = the largest)");
    }
    s.kind = PlaneSelector::Kind::Rank;
    s.rank = static_cast<int>(rank);
  }
  return s;
}

/// `real_surfaces: {default: MATERIAL, regions: [{rect: [x, y, w, h] | plane: SELECTOR,
/// MATERIAL}]}`.
void readRealSurfaces(YamlMap& m, MixedRealityScene& scene) {
  YamlMap rm = section(m, "real_surfaces");
  RealMaterial& fallback = scene.scene.realMaterials[0];
  if (rm.has("default")) {
    YamlMap dm = rm.child("default");
    readRealMaterial(dm, fallback);
    dm.finish();
  }
  if (rm.has("regions")) {
    const YAML::Node list = rm.node("regions");
    if (!list.IsSequence()) rm.fail(list, "real_surfaces.regions: expected a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      YamlMap r(list[i], m.file(), "real_surfaces.regions[" + std::to_string(i) + "]");
      RealRegion region;
      std::vector<int> rect;
      if (r.has("plane") == r.has("rect")) {
        r.fail(list[i], r.what() +
                            ": one of 'rect: [x, y, width, height]' (pixels) or 'plane: ground | "
                            "largest | N' is required");
      }
      if (r.has("plane")) {
        region.plane = readPlaneSelector(r);
      } else if (!r.read("rect", rect, "[x, y, width, height] in output pixels") ||
                 rect.size() != 4 || rect[2] <= 0 || rect[3] <= 0) {
        r.fail(list[i], r.what() + ": 'rect: [x, y, width, height]' (pixels) is required");
      } else {
        region.rect = cv::Rect(rect[0], rect[1], rect[2], rect[3]);
      }
      region.material = fallback;
      readRealMaterial(r, region.material);
      r.finish();
      scene.regions.push_back(region);
    }
    if (scene.regions.size() + 1 > static_cast<std::size_t>(kMaxRealRegions)) {
      rm.fail(list, "real_surfaces.regions: at most 62 regions");
    }
  }
  rm.finish();
}

void readLights(YamlMap& m, MixedRealityScene& scene) {
  const YAML::Node list = m.node("lights");
  if (!list.IsSequence()) m.fail(list, "scene.lights: expected a list");
  if (list.size() > 8) m.fail(list, "scene.lights: at most 8 lights");
  for (std::size_t i = 0; i < list.size(); ++i) {
    YamlMap lm(list[i], m.file(), "lights[" + std::to_string(i) + "]");
    bool estimated = false;
    scene.scene.lights.push_back(readLight(lm, estimated));
    if (estimated) scene.estimatedLights.push_back(i);
  }
}

/// Reads the name under `key` into `out` through `parse`, whose InputError (an unknown name)
/// becomes one at the key's line.
template <typename T, typename Parse>
void readParsed(YamlMap& m, const char* key, const char* expected, Parse parse, T& out) {
  std::string name;
  if (!m.read(key, name, expected)) return;
  try {
    out = parse(name);
  } catch (const InputError& e) {
    m.fail(m.node(key), m.what() + "." + key + ": " + e.what());
  }
}

/// `environment: {type: estimated, method, backend, size, every}` beyond the type.
EstimatedEnvironmentOptions readEstimatedEnvironment(YamlMap& em) {
  EstimatedEnvironmentOptions est;
  EnvironmentOptions& eo = est.estimator;
  eo.faceSize = 64;
  readParsed(em, "method", "single, lut, stitch or stitch+lut", parseEnvironmentMethod, eo.method);
  readParsed(em, "backend", "cpu or gl", parseEnvironmentBackend, eo.backend);
  float size = static_cast<float>(eo.faceSize), every = static_cast<float>(est.refilterEvery);
  em.number("size", size, 8.0f, 512.0f);
  em.number("every", every, 1.0f, 1e6f);
  eo.faceSize = 1 << static_cast<int>(std::lround(std::log2(size)));
  if (eo.faceSize != static_cast<int>(size)) {
    em.fail(em.node("size"), "environment.size: expected a power of two");
  }
  est.refilterEvery = static_cast<int>(every);
  return est;
}

void readEnvironment(YamlMap& m, SceneFile& out) {
  YamlMap em = section(m, "environment");
  std::string type = "camera";
  em.read("type", type, "camera, constant, estimated or none");
  Environment& env = out.scene.scene.environment;
  if (type == "camera") {
    env.source = Environment::Source::CameraImage;
  } else if (type == "estimated") {
    // Until the first estimate exists the camera image lights the scene.
    env.source = Environment::Source::CameraImage;
    out.options.estimatedEnvironment = readEstimatedEnvironment(em);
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

void readManipulations(YamlMap& m, RenderScene& scene) {
  const YAML::Node list = m.node("manipulations");
  if (!list.IsSequence()) m.fail(list, "scene.manipulations: expected a list");
  for (std::size_t i = 0; i < list.size(); ++i) {
    YamlMap mm(list[i], m.file(), "manipulations[" + std::to_string(i) + "]");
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
    scene.manipulations.push_back(manip);
  }
}

void readRenderOptions(YamlMap& m, RenderOptions& o) {
  YamlMap rm = section(m, "render");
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
  if (rm.has("ambient_occlusion")) {  // {enabled, radius (m), intensity}
    YamlMap am = rm.child("ambient_occlusion");
    am.read("enabled", o.ambientOcclusion.enabled, "true or false");
    am.number("radius", o.ambientOcclusion.radius, 1e-3f, 10.0f);
    am.number("intensity", o.ambientOcclusion.intensity, 0.0f, 1.0f);
    am.finish();
  }
  if (rm.has("reflections")) {  // {enabled, max_roughness, max_distance (m), thickness (m)}
    YamlMap fm = rm.child("reflections");
    fm.read("enabled", o.reflections.enabled, "true or false");
    fm.number("max_roughness", o.reflections.maxRoughness, 0.01f, 1.0f);
    fm.number("max_distance", o.reflections.maxDistance, 1e-2f, 100.0f);
    fm.number("thickness", o.reflections.thickness, 1e-3f, 10.0f);
    fm.finish();
  }
  rm.finish();
}

/// `camera: {response: srgb | srgb+knee | reinhard, camera_exposure: E, white: W}`: the camera's
/// response (docs/design.md section 7), distinct from the display exposure `render: {exposure}`.
void readCameraResponse(YamlMap& m, CameraResponse& r) {
  YamlMap cm = section(m, "camera");
  std::string name = toString(r.curve);
  if (cm.read("response", name, "srgb, srgb+knee or reinhard")) {
    const std::optional<CameraResponse::Curve> curve = parseResponseCurve(name);
    if (!curve) {
      cm.fail(cm.node("response"),
              "camera.response: '" + name + "' (expected srgb, srgb+knee or reinhard)");
    }
    r.curve = *curve;
  }
  cm.number("camera_exposure", r.exposure, 1e-3f, 1e3f);
  cm.number("white", r.white, 1.0f, 1e3f);
  cm.finish();
}

}  // namespace

SceneFile readSceneFile(const std::string& path) {
  SceneFile out;
  out.path = path;
  out.scene.scene.environment.source = Environment::Source::CameraImage;
  YamlMap m(loadYamlFile(path, "scene file"), path, "scene");
  readSourceAndFrames(m, out);
  if (m.has("objects")) readObjects(m, out.scene.scene);
  if (m.has("real_surfaces")) readRealSurfaces(m, out.scene);
  if (m.has("lights")) readLights(m, out.scene);
  if (m.has("environment")) readEnvironment(m, out);
  if (m.has("manipulations")) readManipulations(m, out.scene.scene);
  if (m.has("render")) readRenderOptions(m, out.options.render);
  if (m.has("camera")) readCameraResponse(m, out.options.render.camera);
  if (m.has("conditioning")) {
    YamlMap cm = section(m, "conditioning");
    readConditioning(cm, out.options.conditioning);
  }
  if (m.has("normals")) {
    YamlMap nm = section(m, "normals");
    readNormals(nm, out.options.normals);
  }
  m.finish();
  return out;
}

}  // namespace geomr::cli
