// Frame order (thesis 4.1): shadows, G-Buffer, lighting + background, histogram, tone mapping,
// FXAA, read back.

#include "geomr/lighting/renderer.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer_gl.hpp"
#include "geomr/gl/gl_context.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

constexpr int kMaxLights = 8;
constexpr int kMaxShadowedLights = 4;
// Texture units of lighting.frag (0..3: real_surface.glsl).
constexpr GLuint kUnitGb1 = 4, kUnitGb2 = 5, kUnitGb3 = 6, kUnitGbDepth = 7, kUnitCoverage = 8,
                 kUnitNormalOriginal = 9, kUnitShadow = 10, kUnitEnvSpecular = 11,
                 kUnitEnvIrradiance = 12, kUnitDfg = 13;

/// Maps [-1, 1]^3 clip results to [0, 1]^3 texture coordinates and window depth.
Eigen::Matrix4f biasMatrix() {
  Eigen::Matrix4f b = Eigen::Matrix4f::Identity() * 0.5f;
  b(3, 3) = 1.0f;
  b.block<3, 1>(0, 3) = Eigen::Vector3f::Constant(0.5f);
  return b;
}

/// Orthonormal frame (rows x, y, z) with z along `forward`.
Eigen::Matrix3f frameAlong(const Eigen::Vector3f& forward) {
  const Eigen::Vector3f z = forward.normalized();
  const Eigen::Vector3f a =
      std::abs(z.y()) < 0.9f ? Eigen::Vector3f::UnitY() : Eigen::Vector3f::UnitX();
  const Eigen::Vector3f x = a.cross(z).normalized();
  const Eigen::Vector3f y = z.cross(x);
  Eigen::Matrix3f r;
  r.row(0) = x;
  r.row(1) = y;
  r.row(2) = z;
  return r;
}

float luminance(const cv::Vec3f& c) { return 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2]; }

}  // namespace

void RenderOptions::validate() const {
  if (shadowMapSize < 64 || shadowMapSize > 8192) {
    throw PreconditionError("RenderOptions: shadowMapSize must be in 64..8192");
  }
  if (pcfRadius < 0 || pcfRadius > 4) throw PreconditionError("RenderOptions: pcfRadius 0..4");
  if (realShadowGridStep < 1 || realShadowGridStep > 16) {
    throw PreconditionError("RenderOptions: realShadowGridStep 1..16");
  }
  if (!(softEdge > 0.0f)) throw PreconditionError("RenderOptions: softEdge must be > 0");
  if (!(toneMapKnee > 0.0f && toneMapKnee < 1.0f)) {
    throw PreconditionError("RenderOptions: toneMapKnee must be in (0, 1)");
  }
  const auto& e = exposure;
  if (!(e.fixedExposure > 0.0f) || !(e.percentile > 0.0f && e.percentile < 1.0f) ||
      !(e.target > 0.0f) || !(e.adaptationRate > 0.0f && e.adaptationRate <= 1.0f) ||
      !(e.minExposure > 0.0f && e.minExposure <= e.maxExposure)) {
    throw PreconditionError("RenderOptions: invalid exposure options");
  }
}

struct Renderer::Impl {
  GlContext& context;
  RenderOptions options;
  GBuffer gbuffer;
  int width, height;
  gl::Texture shadowMaps;
  std::vector<gl::Framebuffer> shadowFbos;
  gl::Texture hdr, shadowAov, ldr, ldrAa, realNormalOriginal, manipulationMask, realDepthOriginal;
  gl::Framebuffer lightingFbo, tonemapFbo, fxaaFbo;
  gl::Program lighting, tonemap, fxaa, shadowMesh, shadowReal;
  gl::VertexArray emptyVao;
  EnvironmentTextures environment;
  const EnvironmentMaps* uploadedMaps = nullptr;
  float exposure;
  gl::PassTimer timer;

  Impl(GlContext& c, const CameraIntrinsics& k, const RenderOptions& o)
      : context(c),
        options(o),
        gbuffer(c, k, o.clip),
        width(k.width),
        height(k.height),
        exposure(o.exposure.fixedExposure) {
    const int s = o.shadowMapSize;
    shadowMaps = gl::makeTexture2DArray(GL_DEPTH_COMPONENT32F, s, s, 2 * kMaxShadowedLights, true);
    glTextureParameteri(shadowMaps.id(), GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
    glTextureParameteri(shadowMaps.id(), GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
    for (int l = 0; l < 2 * kMaxShadowedLights; ++l) {
      shadowFbos.push_back(gl::makeDepthLayerFramebuffer(shadowMaps.id(), l));
    }
    const int levels = 1 + static_cast<int>(std::floor(std::log2(std::max(width, height))));
    hdr = gl::makeTexture2D(GL_RGBA16F, width, height, std::min(levels, 4), true);
    shadowAov = gl::makeTexture2D(GL_R8, width, height);
    ldr = gl::makeTexture2D(GL_RGBA8, width, height, 1, true);
    ldrAa = gl::makeTexture2D(GL_RGBA8, width, height);
    realNormalOriginal = gl::makeTexture2D(GL_RGB32F, width, height);
    manipulationMask = gl::makeTexture2D(GL_R8, width, height);
    realDepthOriginal = gl::makeTexture2D(GL_R32F, width, height);
    lightingFbo = gl::makeFramebuffer({hdr.id(), shadowAov.id()}, 0);
    tonemapFbo = gl::makeFramebuffer({ldr.id()}, 0);
    fxaaFbo = gl::makeFramebuffer({ldrAa.id()}, 0);
    const std::vector<gl::ShaderLookup> lookups = {gl::lightingShaderSource,
                                                   gl::gbufferShaderSource, gl::commonShaderSource};
    lighting = gl::Program(
        lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "lighting.frag"}});
    tonemap = gl::Program(
        lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "tonemap.frag"}});
    fxaa = gl::Program(lookups,
                       {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "fxaa.frag"}});
    shadowMesh = gl::Program(
        lookups, {{GL_VERTEX_SHADER, "shadow_mesh.vert"}, {GL_FRAGMENT_SHADER, "depth_only.frag"}});
    shadowReal = gl::Program(
        lookups, {{GL_VERTEX_SHADER, "shadow_real.vert"}, {GL_FRAGMENT_SHADER, "depth_only.frag"}});
    emptyVao = gl::makeEmptyVertexArray();
    c.checkErrors("renderer creation");
  }
};

Renderer::Renderer(GlContext& context, const CameraIntrinsics& k, const RenderOptions& options) {
  options.validate();
  mImpl = std::make_unique<Impl>(context, k, options);
}

Renderer::~Renderer() = default;

const CameraIntrinsics& Renderer::intrinsics() const { return mImpl->gbuffer.intrinsics(); }
const GBuffer& Renderer::gbuffer() const { return mImpl->gbuffer; }

namespace {

struct ShadowSetup {
  int layer = -1;
  Eigen::Matrix4f lightClipFromCamera = Eigen::Matrix4f::Identity();
  float normalOffset = 0.0f;
};

/// Camera-frame points that bound the casters and receivers of shadows.
struct ShadowBounds {
  std::vector<Eigen::Vector3f> casters;  ///< corners of virtual casters' boxes
  std::vector<Eigen::Vector3f> all;      ///< plus sampled real points
};

ShadowSetup directionalShadow(const Eigen::Vector3f& travel, const ShadowBounds& b, int size) {
  ShadowSetup s;
  const Eigen::Matrix3f r = frameAlong(travel);
  Eigen::AlignedBox3f casters, all;
  for (const auto& p : b.casters) casters.extend(r * p);
  for (const auto& p : b.all) all.extend(r * p);
  // A caster's shadow lies inside its footprint across the light: only that region needs texels.
  Eigen::Vector2f lo = casters.min().head<2>(), hi = casters.max().head<2>();
  const Eigen::Vector2f margin = 0.05f * (hi - lo) + Eigen::Vector2f::Constant(0.01f);
  lo -= margin;
  hi += margin;
  const float zmin = all.min().z() - 0.1f, zmax = all.max().z() + 0.1f;
  Eigen::Matrix4f ortho = Eigen::Matrix4f::Identity();
  ortho(0, 0) = 2.0f / (hi.x() - lo.x());
  ortho(0, 3) = -(hi.x() + lo.x()) / (hi.x() - lo.x());
  ortho(1, 1) = 2.0f / (hi.y() - lo.y());
  ortho(1, 3) = -(hi.y() + lo.y()) / (hi.y() - lo.y());
  ortho(2, 2) = 2.0f / (zmax - zmin);
  ortho(2, 3) = -(zmax + zmin) / (zmax - zmin);
  Eigen::Matrix4f view = Eigen::Matrix4f::Identity();
  view.topLeftCorner<3, 3>() = r;
  s.lightClipFromCamera = ortho * view;
  s.normalOffset = 1.0f * std::max(hi.x() - lo.x(), hi.y() - lo.y()) / static_cast<float>(size);
  return s;
}

ShadowSetup spotShadow(const Eigen::Vector3f& position, const Eigen::Vector3f& travel,
                       float outerAngle, float range, int size) {
  ShadowSetup s;
  const Eigen::Matrix3f r = frameAlong(travel);
  Eigen::Matrix4f view = Eigen::Matrix4f::Identity();
  view.topLeftCorner<3, 3>() = r;
  view.block<3, 1>(0, 3) = -r * position;
  const float fov = std::min(2.0f * outerAngle + 0.1f, 3.0f);
  s.lightClipFromCamera = clipFromPinhole(size, fov, ClipRange{0.05f, range}) * view;
  s.normalOffset = 1.5f * 2.0f * std::tan(0.5f * fov) / static_cast<float>(size);
  return s;
}

cv::Mat readTexture(GLuint t, int level, int w, int h, int type, GLenum format, GLenum glType) {
  cv::Mat m(h, w, type);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glGetTextureImage(t, level, format, glType, static_cast<GLsizei>(m.total() * m.elemSize()),
                    m.data);
  return m;
}

}  // namespace

RenderOutput Renderer::render(const RenderScene& scene, const FrameInput& frame, bool aovs) {
  Impl& m = *mImpl;
  GBufferState& gs = m.gbuffer.state();
  const CameraIntrinsics& k = gs.k;
  if (scene.lights.size() > static_cast<std::size_t>(kMaxLights)) {
    throw PreconditionError("Renderer: at most 8 lights");
  }
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    scene.lights[i].validate(("light " + std::to_string(i)).c_str());
  }
  m.context.makeCurrent();
  const Eigen::Matrix4d worldToCameraD = frame.cameraToWorld.inverse().matrix();
  const Eigen::Matrix4f worldToCamera = worldToCameraD.cast<float>();
  const Eigen::Matrix3f rotWorldToCamera = worldToCamera.topLeftCorner<3, 3>();

  // Manipulations change a copy of the real depth and normals (docs/design.md section 6).
  RealSurfaceInput real{frame.depth, frame.normals, frame.color, frame.regions};
  cv::Mat manipulated = cv::Mat::zeros(height(), width(), CV_8UC1);
  if (!scene.manipulations.empty()) {
    real.depth = frame.depth.clone();
    real.normals = frame.normals.clone();
    for (const auto& manip : scene.manipulations) {
      Heightfield f = manip.field;
      f.centre = (worldToCamera * manip.field.centre.homogeneous()).head<3>();
      f.up = (rotWorldToCamera * manip.field.up).normalized();
      cv::Mat mask;
      applyHeightfield(f, k, real.depth, real.normals, &mask);
      manipulated |= mask;
    }
  }
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage2D(m.manipulationMask.id(), 0, 0, 0, width(), height(), GL_RED, GL_UNSIGNED_BYTE,
                      manipulated.data);
  const bool anyManipulated = cv::countNonZero(manipulated) > 0;
  {
    const cv::Mat d = frame.depth.isContinuous() ? frame.depth : frame.depth.clone();
    glTextureSubImage2D(m.realDepthOriginal.id(), 0, 0, 0, width(), height(), GL_RED, GL_FLOAT,
                        d.data);
  }
  m.timer.begin("upload");
  m.gbuffer.setRealSurfaces(real, scene.realMaterials);
  {
    const cv::Mat n = frame.normals.isContinuous() ? frame.normals : frame.normals.clone();
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage2D(m.realNormalOriginal.id(), 0, 0, 0, width(), height(), GL_RGB, GL_FLOAT,
                        n.data);
  }
  if (scene.environment.source == Environment::Source::Maps) {
    if (!scene.environment.maps) throw PreconditionError("Renderer: environment maps missing");
    if (m.uploadedMaps != scene.environment.maps.get()) {
      m.environment.upload(*scene.environment.maps);
      m.uploadedMaps = scene.environment.maps.get();
    }
  }

  std::vector<VirtualDraw> draws;
  for (const auto& o : scene.objects) {
    draws.push_back({o.mesh, worldToCamera * o.objectToWorld, o.material});
  }

  // --- shadows ---------------------------------------------------------------------------------
  m.timer.begin("shadows");
  ShadowBounds bounds;
  for (const auto& d : draws) {
    if (!d.mesh) throw PreconditionError("Renderer: object without mesh");
    const Eigen::AlignedBox3f box = d.mesh->bounds();
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3f corner = box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c));
      bounds.casters.push_back((d.objectToCamera * corner.homogeneous()).head<3>());
    }
  }
  for (int y = 0; y < height(); y += 2) {
    for (int x = 0; x < width(); x += 2) {
      const float z = real.depth.at<float>(y, x);
      if (z > 0.0f && manipulated.at<std::uint8_t>(y, x)) {
        bounds.casters.emplace_back(static_cast<float>((x - k.cx) / k.fx * z),
                                    static_cast<float>((y - k.cy) / k.fy * z), z);
      }
    }
  }
  bounds.all = bounds.casters;
  for (int y = 0; y < height(); y += 8) {
    for (int x = 0; x < width(); x += 8) {
      const float z = real.depth.at<float>(y, x);
      if (z > 0.0f) {
        bounds.all.emplace_back(static_cast<float>((x - k.cx) / k.fx * z),
                                static_cast<float>((y - k.cy) / k.fy * z), z);
      }
    }
  }
  std::vector<ShadowSetup> shadows(scene.lights.size());
  int nextLayer = 0;
  const int size = m.options.shadowMapSize;
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glEnable(GL_POLYGON_OFFSET_FILL);
  glPolygonOffset(1.5f, 2.0f);
  glViewport(0, 0, size, size);
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    if (!l.shadows || l.type == Light::Type::Point || l.type == Light::Type::Area ||
        (bounds.casters.empty() && !anyManipulated) || nextLayer >= 2 * kMaxShadowedLights) {
      continue;
    }
    const Eigen::Vector3f travel = rotWorldToCamera * l.direction.normalized();
    ShadowSetup s = l.type == Light::Type::Directional
                        ? directionalShadow(travel, bounds, size)
                        : spotShadow((worldToCamera * l.position.homogeneous()).head<3>(), travel,
                                     l.outerAngle, l.range, size);
    s.layer = nextLayer;
    nextLayer += 2;
    const float one = 1.0f;
    // Virtual casters.
    glBindFramebuffer(GL_FRAMEBUFFER, m.shadowFbos[s.layer].id());
    glClearNamedFramebufferfv(m.shadowFbos[s.layer].id(), GL_DEPTH, 0, &one);
    m.shadowMesh.use();
    for (std::size_t o = 0; o < draws.size(); ++o) {
      if (!scene.objects[o].castsShadows) continue;
      m.shadowMesh.set("uLightClipFromObject",
                       Eigen::Matrix4f(s.lightClipFromCamera * draws[o].objectToCamera));
      gs.meshes.get(draws[o].mesh).draw();
    }
    // Real casters: the depth image as a mesh; manipulated cells join the virtual casters.
    const int step = m.options.realShadowGridStep;
    const Eigen::Vector2i cells((width() - 1) / step, (height() - 1) / step);
    m.shadowReal.use();
    gs.bindRealSurfaces(m.shadowReal);
    glBindTextureUnit(4, m.manipulationMask.id());
    m.shadowReal.set("uManipulationMask", 4);
    m.shadowReal.set("uDepthForShadow", static_cast<int>(kUnitRealDepth));
    m.shadowReal.set("uStep", step);
    glProgramUniform2i(m.shadowReal.id(), m.shadowReal.loc("uCells"), cells.x(), cells.y());
    m.shadowReal.set("uLightClipFromCamera", s.lightClipFromCamera);
    glBindVertexArray(m.emptyVao.id());
    if (anyManipulated) {
      // Into the virtual layer, still bound; pushed further back: it is noisy real geometry.
      glPolygonOffset(4.0f, 16.0f);
      m.shadowReal.set("uMaskMode", 1);
      glDrawArrays(GL_TRIANGLES, 0, 6 * cells.x() * cells.y());
      glPolygonOffset(1.5f, 2.0f);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, m.shadowFbos[s.layer + 1].id());
    glClearNamedFramebufferfv(m.shadowFbos[s.layer + 1].id(), GL_DEPTH, 0, &one);
    glBindTextureUnit(5, m.realDepthOriginal.id());
    m.shadowReal.set("uDepthForShadow", 5);
    m.shadowReal.set("uMaskMode", 0);
    glDrawArrays(GL_TRIANGLES, 0, 6 * cells.x() * cells.y());
    s.lightClipFromCamera = biasMatrix() * s.lightClipFromCamera;
    shadows[i] = s;
  }
  glDisable(GL_POLYGON_OFFSET_FILL);
  m.context.checkErrors("shadow maps");

  // --- G-Buffer --------------------------------------------------------------------------------
  m.timer.begin("gbuffer");
  m.gbuffer.fill(draws, m.options.softEdge);

  // --- lighting --------------------------------------------------------------------------------
  m.timer.begin("lighting");
  glBindFramebuffer(GL_FRAMEBUFFER, m.lightingFbo.id());
  glViewport(0, 0, width(), height());
  glDisable(GL_DEPTH_TEST);
  const gl::Program& p = m.lighting;
  p.use();
  gs.bindRealSurfaces(p);
  const std::pair<const char*, std::pair<GLuint, GLuint>> samplers[] = {
      {"uGb1", {kUnitGb1, gs.gb1.id()}},
      {"uGb2", {kUnitGb2, gs.gb2.id()}},
      {"uGb3", {kUnitGb3, gs.gb3.id()}},
      {"uGbDepth", {kUnitGbDepth, gs.depth.id()}},
      {"uGbCoverage", {kUnitCoverage, gs.coverage.id()}},
      {"uRealNormalOriginal", {kUnitNormalOriginal, m.realNormalOriginal.id()}},
      {"uShadowMaps", {kUnitShadow, m.shadowMaps.id()}}};
  for (const auto& [name, unit] : samplers) {
    glBindTextureUnit(unit.first, unit.second);
    p.set(name, static_cast<int>(unit.first));
  }
  m.environment.bind(p, kUnitEnvSpecular, kUnitEnvIrradiance, kUnitDfg,
                     scene.environment.source == Environment::Source::Maps);
  p.set("uShadowMapTexel", 1.0f / static_cast<float>(size));
  p.set("uPcfRadius", m.options.pcfRadius);
  p.set("uShadowBias", m.options.shadowBias);
  // 1.5 cm per metre of depth: beyond the Kinect's depth noise at the grid step (docs/design.md
  // section 4 model).
  p.set("uRealCasterOffset", 0.015f);
  p.set("uDiffuseModel", m.options.burleyDiffuse ? 1 : 0);
  p.set("uKnee", m.options.toneMapKnee);
  p.set("uExposure", m.exposure);
  p.set("uLightCount", static_cast<int>(scene.lights.size()));
  p.set("uAreaSamples", 8);
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    auto name = [&](const char* base) {
      static thread_local std::string s;
      s = std::string(base) + "[" + std::to_string(i) + "]";
      return s.c_str();
    };
    p.set(name("uLightType"), l.type == Light::Type::Directional ? 0
                              : l.type == Light::Type::Point     ? 1
                              : l.type == Light::Type::Spot      ? 2
                                                                 : 3);
    if (l.type == Light::Type::Area) {
      const Eigen::Matrix3f frame = frameAlong(rotWorldToCamera * l.direction.normalized());
      p.set(name("uLightAxisU"), Eigen::Vector3f(0.5f * l.size.x() * frame.row(0).transpose()));
      p.set(name("uLightAxisV"), Eigen::Vector3f(0.5f * l.size.y() * frame.row(1).transpose()));
    }
    p.set(name("uLightColor"), Eigen::Vector3f(l.color * l.intensity));
    p.set(name("uLightDirection"), Eigen::Vector3f(rotWorldToCamera * l.direction.normalized()));
    p.set(name("uLightPosition"),
          Eigen::Vector3f((worldToCamera * l.position.homogeneous()).head<3>()));
    p.set(name("uLightRange"), l.range);
    const float cosOuter = std::cos(l.outerAngle), cosInner = std::cos(l.innerAngle);
    const float scale = 1.0f / std::max(cosInner - cosOuter, 1e-4f);
    p.set(name("uLightSpot"), Eigen::Vector2f(scale, -cosOuter * scale));
    p.set(name("uLightShadowLayer"), shadows[i].layer);
    p.set(name("uLightShadowMatrix"), shadows[i].lightClipFromCamera);
    p.set(name("uLightShadowOffset"), shadows[i].normalOffset);
  }
  const Environment& env = scene.environment;
  p.set("uEnvironment", env.source == Environment::Source::Constant      ? 0
                        : env.source == Environment::Source::CameraImage ? 1
                                                                         : 2);
  p.set("uAmbient", env.radiance);
  p.set("uEnvironmentIntensity", env.intensity);
  p.set("uCameraToWorldRotation", Eigen::Matrix3f(rotWorldToCamera.transpose()));
  p.set("uCameraLods", std::floor(std::log2(static_cast<float>(std::max(width(), height())))));
  glBindVertexArray(m.emptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  m.context.checkErrors("lighting");

  RenderOutput out;
  out.exposure = m.exposure;

  // --- histogram exposure for the next frame ---------------------------------------------------
  if (m.options.exposure.automatic) {
    m.timer.begin("histogram");
    // Only virtual pixels: real pixels are the camera image passed through the inverse of the
    // same exposure, so they cannot tell the exposure anything (and would make it run away).
    const int level = 3;
    const int w = width(), h = height();
    const cv::Mat full = readTexture(m.hdr.id(), 0, w, h, CV_32FC4, GL_RGBA, GL_FLOAT);
    const cv::Mat coverage =
        readTexture(gs.coverage.id(), 0, w, h, CV_8UC1, GL_RED, GL_UNSIGNED_BYTE);
    // Log2-luminance histogram over [-12, 6] EV, 64 bins, every 8th pixel.
    constexpr int kBins = 64;
    constexpr float kLo = -12.0f, kHi = 6.0f;
    std::vector<int> histogram(kBins, 0);
    int total = 0;
    for (int y = 0; y < h; y += 1 << level) {
      for (int x = 0; x < w; x += 1 << level) {
        if (coverage.at<std::uint8_t>(y, x) < 128) continue;
        const cv::Vec4f c = full.at<cv::Vec4f>(y, x);
        const float lum = luminance({c[0], c[1], c[2]});
        if (!(lum > 0.0f)) continue;
        const float ev = std::clamp(std::log2(lum), kLo, kHi - 1e-3f);
        ++histogram[static_cast<int>((ev - kLo) / (kHi - kLo) * kBins)];
        ++total;
      }
    }
    if (total > 0) {
      const int wanted = static_cast<int>(m.options.exposure.percentile * total);
      int sum = 0, bin = 0;
      while (bin < kBins - 1 && sum + histogram[bin] <= wanted) sum += histogram[bin++];
      const float lum = std::exp2(kLo + (bin + 0.5f) * (kHi - kLo) / kBins);
      const auto& e = m.options.exposure;
      const float targetExposure = std::clamp(e.target / lum, e.minExposure, e.maxExposure);
      m.exposure = std::exp2((1.0f - e.adaptationRate) * std::log2(m.exposure) +
                             e.adaptationRate * std::log2(targetExposure));
    }
  }

  // --- tone mapping and FXAA -------------------------------------------------------------------
  m.timer.begin("tonemap");
  glBindFramebuffer(GL_FRAMEBUFFER, m.tonemapFbo.id());
  m.tonemap.use();
  glBindTextureUnit(0, m.hdr.id());
  m.tonemap.set("uHdr", 0);
  m.tonemap.set("uKnee", m.options.toneMapKnee);
  m.tonemap.set("uExposure", out.exposure);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  GLuint finalTexture = m.ldr.id();
  if (m.options.fxaa) {
    m.timer.begin("fxaa");
    glBindFramebuffer(GL_FRAMEBUFFER, m.fxaaFbo.id());
    m.fxaa.use();
    glBindTextureUnit(0, m.ldr.id());
    glBindTextureUnit(1, gs.coverage.id());
    m.fxaa.set("uLdr", 0);
    m.fxaa.set("uCoverage", 1);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    finalTexture = m.ldrAa.id();
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  m.timer.begin("readback");
  const cv::Mat rgba =
      readTexture(finalTexture, 0, width(), height(), CV_8UC4, GL_RGBA, GL_UNSIGNED_BYTE);
  cv::cvtColor(rgba, out.image, cv::COLOR_RGBA2RGB);
  if (aovs) {
    const cv::Mat hdr4 = readTexture(m.hdr.id(), 0, width(), height(), CV_32FC4, GL_RGBA, GL_FLOAT);
    cv::cvtColor(hdr4, out.hdr, cv::COLOR_RGBA2RGB);
    out.shadow =
        readTexture(m.shadowAov.id(), 0, width(), height(), CV_8UC1, GL_RED, GL_UNSIGNED_BYTE);
    const GBufferImages g = m.gbuffer.download();
    out.virtualMask = cv::Mat::zeros(height(), width(), CV_8UC1);
    for (int y = 0; y < height(); ++y) {
      for (int x = 0; x < width(); ++x) {
        if (g.materialId.at<std::uint8_t>(y, x) >= kFirstVirtualMaterialId &&
            g.coverage.at<float>(y, x) >= 0.5f) {
          out.virtualMask.at<std::uint8_t>(y, x) = 255;
        }
      }
    }
    out.normal = g.normal;
    out.depth = g.depth;
    out.albedo = g.albedo;
  }
  out.gpuMs = m.timer.collect();
  m.context.checkErrors("frame");
  return out;
}

int Renderer::width() const { return mImpl->width; }
int Renderer::height() const { return mImpl->height; }

}  // namespace geomr
