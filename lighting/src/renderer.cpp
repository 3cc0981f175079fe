// The mixed-reality renderer as a sequence of passes, one method each (as Filament's
// PostProcessManager), in the frame order of thesis 4.1: upload, shadow maps, G-Buffer fill,
// ambient occlusion (ambient_occlusion.hpp), lighting (the background, the camera image on real
// surfaces, is shaded in the same pass), histogram exposure for the next frame, tone mapping,
// FXAA, read back (image and AOVs).
// render() only validates the frame and runs the passes; each GPU pass is one PassTimer entry.

#include "geomr/lighting/renderer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "ambient_occlusion.hpp"
#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/gbuffer/gbuffer_textures.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/gl/mesh_cache.hpp"
#include "geomr/gl/texture_io.hpp"
#include "lighting_gl.hpp"
#include "ltc_textures.hpp"
#include "point_shadows.hpp"
#include "screen_space_reflections.hpp"

namespace geomr {

namespace {

constexpr int kMaxLights = 8;
constexpr int kMaxShadowedLights = 4;
// Texture units of lighting.frag; those below kFirstFreeTextureUnit are real_surface.glsl's.
constexpr GLuint kUnitGb1 = kFirstFreeTextureUnit, kUnitGb2 = 5, kUnitGb3 = 6, kUnitGbDepth = 7,
                 kUnitCoverage = 8, kUnitNormalOriginal = 9, kUnitShadow = 10,
                 kUnitEnvSpecular = 11, kUnitEnvIrradiance = 12, kUnitDfg = 13, kUnitLtc = 14,
                 kUnitPointShadow = 15, kUnitAmbientOcclusion = 16;
// lighting.frag samples 17 textures: one more than GL 4.5 guarantees (16), fewer than every
// desktop driver offers (Mesa, NVIDIA, AMD: 32).
constexpr GLint kTextureUnitsNeeded = kUnitAmbientOcclusion + 1;
// Texture units of shadow_real.vert besides real_surface.glsl's.
constexpr GLuint kUnitManipulationMask = kFirstFreeTextureUnit, kUnitDepthOriginal = 5;
// The exposure histogram samples every 8th pixel of every 8th row.
constexpr int kHistogramStride = 8;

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

/// Camera-frame point of pixel (x, y) at depth z (metres).
Eigen::Vector3f backproject(const CameraIntrinsics& k, int x, int y, float z) {
  return Eigen::Vector3f(static_cast<float>((x - k.cx) / k.fx * z),
                         static_cast<float>((y - k.cy) / k.fy * z), z);
}

/// uLightType of lighting.frag.
int lightTypeIndex(Light::Type type) {
  switch (type) {
    case Light::Type::Directional:
      return 0;
    case Light::Type::Point:
      return 1;
    case Light::Type::Spot:
      return 2;
    default:
      return 3;
  }
}

/// uEnvironment of lighting.frag.
int environmentIndex(Environment::Source source) {
  switch (source) {
    case Environment::Source::Constant:
      return 0;
    case Environment::Source::CameraImage:
      return 1;
    default:
      return 2;
  }
}

/// The shadow maps of one light: layers `layer` (virtual casters and manipulated real cells)
/// and `layer + 1` (the original real geometry) of the shadow-map array, or of the cube-map
/// array for a point light (point_shadows.hpp).
struct ShadowSetup {
  int layer = -1;  ///< -1: the light casts no shadow this frame
  Eigen::Matrix4f lightClipFromCamera = Eigen::Matrix4f::Identity();
  float normalOffset = 0.0f;
};

/// The programs that draw the casters of one kind of shadow map: virtual meshes
/// (shadow_mesh.vert) and the real grid (shadow_real.vert).
struct ShadowCasterPrograms {
  const gl::Program& mesh;
  const gl::Program& real;
};

/// Camera-frame points that bound the casters and receivers of shadows.
struct ShadowBounds {
  std::vector<Eigen::Vector3f> casters;  ///< corners of virtual casters' boxes
  std::vector<Eigen::Vector3f> all;      ///< plus sampled real points
};

/// Casters: the corners of the objects' boxes and every 2nd manipulated real pixel (they move
/// with the virtual world); receivers besides: every 8th real pixel.
ShadowBounds shadowBounds(const std::vector<VirtualDraw>& draws, const cv::Mat& depth,
                          const cv::Mat& manipulated, const CameraIntrinsics& k) {
  ShadowBounds bounds;
  for (const auto& d : draws) {
    const Eigen::AlignedBox3f box = d.mesh->bounds();
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3f corner = box.corner(static_cast<Eigen::AlignedBox3f::CornerType>(c));
      bounds.casters.push_back((d.objectToCamera * corner.homogeneous()).head<3>());
    }
  }
  for (int y = 0; y < depth.rows; y += 2) {
    for (int x = 0; x < depth.cols; x += 2) {
      const float z = depth.at<float>(y, x);
      if (z > 0.0f && manipulated.at<std::uint8_t>(y, x)) {
        bounds.casters.push_back(backproject(k, x, y, z));
      }
    }
  }
  bounds.all = bounds.casters;
  for (int y = 0; y < depth.rows; y += 8) {
    for (int x = 0; x < depth.cols; x += 8) {
      const float z = depth.at<float>(y, x);
      if (z > 0.0f) bounds.all.push_back(backproject(k, x, y, z));
    }
  }
  return bounds;
}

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

/// The uniforms of camera_response.glsl.
void setCameraResponseUniforms(const gl::Program& p, const CameraResponse& r) {
  p.set("uResponse", static_cast<int>(r.curve));
  p.set("uCameraExposure", r.exposure);
  p.set("uResponseWhite", r.white);
  p.set("uResponseKnee", r.knee);
}

/// What the passes of one frame share, in the output camera's frame.
struct FrameState {
  Eigen::Matrix4f worldToCamera;
  Eigen::Matrix3f rotWorldToCamera;
  RealSurfaceInput real;  ///< the frame's real surfaces after the manipulations
  cv::Mat manipulated;    ///< CV_8UC1, 255 where a manipulation moved the surface
  bool anyManipulated = false;
  std::vector<VirtualDraw> draws;    ///< RenderScene::objects in the camera frame
  std::vector<ShadowSetup> shadows;  ///< per light
  float exposure = 1.0f;             ///< from the previous frame's histogram (or fixed)
};

}  // namespace

void ExposureOptions::validate() const {
  if (!(fixedExposure > 0.0f) || !(percentile > 0.0f && percentile < 1.0f) || !(target > 0.0f) ||
      !(adaptationRate > 0.0f && adaptationRate <= 1.0f) ||
      !(minExposure > 0.0f && minExposure <= maxExposure)) {
    throw PreconditionError("ExposureOptions: invalid exposure options");
  }
}

void RenderOptions::validate() const {
  if (shadowMapSize < 64 || shadowMapSize > 8192) {
    throw PreconditionError("RenderOptions: shadowMapSize must be in 64..8192");
  }
  if (pcfRadius < 0 || pcfRadius > 4) throw PreconditionError("RenderOptions: pcfRadius 0..4");
  if (realShadowGridStep < 1 || realShadowGridStep > 16) {
    throw PreconditionError("RenderOptions: realShadowGridStep 1..16");
  }
  if (!(softEdge > 0.0f)) throw PreconditionError("RenderOptions: softEdge must be > 0");
  camera.validate();
  exposure.validate();
  ambientOcclusion.validate();
  reflections.validate();
}

float adaptExposure(const std::vector<float>& luminance, float previousExposure,
                    const ExposureOptions& e) {
  e.validate();
  if (!(previousExposure > 0.0f)) throw PreconditionError("adaptExposure: exposure must be > 0");
  constexpr int kBins = kExposureHistogramBins;
  constexpr float kLo = kExposureHistogramMinEv, kHi = kExposureHistogramMaxEv;
  std::vector<int> histogram(kBins, 0);
  int total = 0;
  for (const float lum : luminance) {
    if (!(lum > 0.0f)) continue;
    const float ev = std::clamp(std::log2(lum), kLo, kHi - 1e-3f);
    ++histogram[static_cast<int>((ev - kLo) / (kHi - kLo) * kBins)];
    ++total;
  }
  if (total == 0) return previousExposure;
  const int wanted = static_cast<int>(e.percentile * total);
  int sum = 0, bin = 0;
  while (bin < kBins - 1 && sum + histogram[bin] <= wanted) sum += histogram[bin++];
  const float key = std::exp2(kLo + (bin + 0.5f) * (kHi - kLo) / kBins);
  const float targetExposure = std::clamp(e.target / key, e.minExposure, e.maxExposure);
  return std::exp2((1.0f - e.adaptationRate) * std::log2(previousExposure) +
                   e.adaptationRate * std::log2(targetExposure));
}

struct Renderer::Impl {
  GlContext& context;
  RenderOptions options;
  std::shared_ptr<gl::MeshCache> meshes;  ///< drawn by the shadow and G-Buffer passes
  GBuffer gbuffer;
  int width, height;
  gl::Texture shadowMaps;
  std::vector<gl::Framebuffer> shadowFbos;
  gl::Texture hdr, shadowAov, ldr, ldrAa, realNormalOriginal, manipulationMask, realDepthOriginal;
  gl::Framebuffer lightingFbo, hdrFbo, tonemapFbo, fxaaFbo;
  gl::Program lighting, tonemap, fxaa, shadowMesh, shadowReal;
  PointShadowMaps pointShadows;
  AmbientOcclusion ambientOcclusion;
  ScreenSpaceReflections reflections;
  gl::VertexArray emptyVao;
  EnvironmentTextures environment;
  LtcTextures ltcTable;  ///< area lights (ltc.glsl)
  const EnvironmentMaps* uploadedMaps = nullptr;
  float exposure;  ///< of the next frame
  gl::PassTimer timer;
  // RenderOptions::profilePasses: the open pass, when it began, the closed ones of the frame.
  std::string wallPass;
  std::chrono::steady_clock::time_point wallStart;
  std::vector<std::pair<std::string, double>> wallMs;

  Impl(GlContext& c, const CameraIntrinsics& k, const RenderOptions& o);

  /// Starts pass `name` (ending the previous one) for the GPU timer and, with profilePasses,
  /// after glFinish for the wall clock.
  void beginPass(const char* name);
  /// Ends the last pass: RenderOutput::gpuMs and wallMs.
  void endPasses(RenderOutput& out);
  /// profilePasses: waits for the GPU, records the open pass's wall time, opens `next` ("": none).
  void closeWallPass(const char* next);

  // The passes, in frame order.
  FrameState prepare(const RenderScene& scene, const FrameInput& frame) const;
  void uploadPass(const RenderScene& scene, const FrameInput& frame, const FrameState& f);
  void shadowPass(const RenderScene& scene, FrameState& f);
  void gbufferPass(const FrameState& f);
  void lightingPass(const RenderScene& scene, const FrameState& f);
  void exposurePass();
  GLuint toneMapPass(float frameExposure);
  GLuint fxaaPass();
  void readbackPass(GLuint finalTexture, bool aovs, RenderOutput& out) const;

  // Parts of the passes.
  void applyManipulations(const RenderScene& scene, const FrameInput& frame, FrameState& f) const;
  void drawShadowLayers(const RenderScene& scene, const FrameState& f,
                        const Eigen::Matrix4f& lightClipFromCamera,
                        const ShadowCasterPrograms& programs,
                        const std::function<void(int)>& beginLayer);
  void setLightUniforms(const gl::Program& p, const RenderScene& scene, const FrameState& f) const;
};

Renderer::Impl::Impl(GlContext& c, const CameraIntrinsics& k, const RenderOptions& o)
    : context(c),
      options(o),
      meshes(std::make_shared<gl::MeshCache>()),
      gbuffer(c, k, o.clip, meshes),
      width(k.width),
      height(k.height),
      pointShadows(o.shadowMapSize / 2),
      ambientOcclusion(k, o.clip, o.ambientOcclusion, meshes),
      reflections(k.width, k.height, o.reflections),
      exposure(o.exposure.fixedExposure) {
  const int s = o.shadowMapSize;
  shadowMaps = gl::makeTexture2DArray(GL_DEPTH_COMPONENT32F, s, s, 2 * kMaxShadowedLights, true);
  glTextureParameteri(shadowMaps.id(), GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
  glTextureParameteri(shadowMaps.id(), GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
  for (int l = 0; l < 2 * kMaxShadowedLights; ++l) {
    shadowFbos.push_back(gl::makeDepthLayerFramebuffer(shadowMaps.id(), l));
  }
  hdr = gl::makeTexture2D(GL_RGBA16F, width, height, std::min(gl::fullMipLevels(width, height), 4),
                          true);
  shadowAov = gl::makeTexture2D(GL_R8, width, height);
  ldr = gl::makeTexture2D(GL_RGBA8, width, height, 1, true);
  ldrAa = gl::makeTexture2D(GL_RGBA8, width, height);
  realNormalOriginal = gl::makeTexture2D(GL_RGB32F, width, height);
  manipulationMask = gl::makeTexture2D(GL_R8, width, height);
  realDepthOriginal = gl::makeTexture2D(GL_R32F, width, height);
  // The reflections' inputs (lighting.frag's outputs 2, 3) only where reflections run.
  lightingFbo = o.reflections.enabled
                    ? gl::makeFramebuffer({hdr.id(), shadowAov.id(), reflections.weightTexture(),
                                           reflections.fallbackTexture()},
                                          0)
                    : gl::makeFramebuffer({hdr.id(), shadowAov.id()}, 0);
  hdrFbo = gl::makeFramebuffer({hdr.id()}, 0);
  tonemapFbo = gl::makeFramebuffer({ldr.id()}, 0);
  fxaaFbo = gl::makeFramebuffer({ldrAa.id()}, 0);
  const std::vector<gl::ShaderLookup> lookups = {gl::lightingShaderSource, gl::gbufferShaderSource,
                                                 gl::commonShaderSource};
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

Renderer::Renderer(GlContext& context, const CameraIntrinsics& k, const RenderOptions& options) {
  options.validate();
  context.makeCurrent();
  GLint units = 0;
  glGetIntegerv(GL_MAX_TEXTURE_IMAGE_UNITS, &units);
  if (units < kTextureUnitsNeeded) {
    throw Error("Renderer: the GL driver '" + context.renderer() + "' offers " +
                std::to_string(units) + " fragment texture units; the lighting pass needs " +
                std::to_string(kTextureUnitsNeeded));
  }
  mImpl = std::make_unique<Impl>(context, k, options);
}

Renderer::~Renderer() = default;

const CameraIntrinsics& Renderer::intrinsics() const { return mImpl->gbuffer.intrinsics(); }
const GBuffer& Renderer::gbuffer() const { return mImpl->gbuffer; }

RenderOutput Renderer::render(const RenderScene& scene, const FrameInput& frame, bool aovs) {
  Impl& m = *mImpl;
  FrameState f = m.prepare(scene, frame);
  m.context.makeCurrent();
  m.beginPass("upload");
  m.uploadPass(scene, frame, f);
  m.beginPass("shadows");
  m.shadowPass(scene, f);
  m.beginPass("gbuffer");
  m.gbufferPass(f);
  if (m.options.ambientOcclusion.enabled) {
    m.beginPass("ao");
    m.ambientOcclusion.render(m.gbuffer, f.draws, m.realDepthOriginal.id(),
                              m.realNormalOriginal.id());
  }
  m.beginPass("lighting");
  m.lightingPass(scene, f);
  if (m.options.reflections.enabled) {
    m.beginPass("reflections");
    m.reflections.apply(m.hdr.id(), m.hdrFbo.id(), m.gbuffer.textures(), m.gbuffer);
  }
  if (m.options.exposure.automatic) {
    m.beginPass("histogram");
    m.exposurePass();
  }
  m.beginPass("tonemap");
  GLuint finalTexture = m.toneMapPass(f.exposure);
  if (m.options.fxaa) {
    m.beginPass("fxaa");
    finalTexture = m.fxaaPass();
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  m.beginPass("readback");
  RenderOutput out;
  out.exposure = f.exposure;
  m.readbackPass(finalTexture, aovs, out);
  m.endPasses(out);
  m.context.checkErrors("frame");
  return out;
}

void Renderer::Impl::beginPass(const char* name) {
  timer.begin(name);
  if (options.profilePasses) closeWallPass(name);
}

void Renderer::Impl::endPasses(RenderOutput& out) {
  out.gpuMs = timer.collect();
  if (!options.profilePasses) return;
  closeWallPass("");
  out.wallMs = std::move(wallMs);
  wallMs.clear();
}

void Renderer::Impl::closeWallPass(const char* next) {
  glFinish();
  const auto now = std::chrono::steady_clock::now();
  if (!wallPass.empty()) {
    wallMs.emplace_back(wallPass,
                        std::chrono::duration<double, std::milli>(now - wallStart).count());
  }
  wallPass = next;
  wallStart = now;
}

int Renderer::width() const { return mImpl->width; }
int Renderer::height() const { return mImpl->height; }

// --- the passes ----------------------------------------------------------------------------------

/// Checks the scene and the frame (before any GL work, so that a rejected frame leaves no pass
/// half done) and puts them into the camera frame: manipulated real surfaces, virtual draws.
FrameState Renderer::Impl::prepare(const RenderScene& scene, const FrameInput& frame) const {
  if (scene.lights.size() > static_cast<std::size_t>(kMaxLights)) {
    throw PreconditionError("Renderer: at most 8 lights");
  }
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    scene.lights[i].validate(("light " + std::to_string(i)).c_str());
  }
  if (scene.environment.source == Environment::Source::Maps && !scene.environment.maps) {
    throw PreconditionError("Renderer: environment maps missing");
  }
  const cv::Size size(width, height);
  constexpr const char* who = "Renderer::render";
  requireImage(frame.color, CV_8UC3, size, who, "color");
  requireImage(frame.depth, CV_32FC1, size, who, "depth");
  requireImage(frame.normals, CV_32FC3, size, who, "normals");
  requireOptionalImage(frame.regions, CV_8UC1, size, who, "regions");

  FrameState f;
  const Eigen::Matrix4d worldToCameraD = frame.cameraToWorld.inverse().matrix();
  f.worldToCamera = worldToCameraD.cast<float>();
  f.rotWorldToCamera = f.worldToCamera.topLeftCorner<3, 3>();
  applyManipulations(scene, frame, f);
  for (const auto& o : scene.objects) {
    if (!o.mesh) throw PreconditionError("Renderer: object without mesh");
    f.draws.push_back({o.mesh, f.worldToCamera * o.objectToWorld, o.material});
  }
  f.shadows.resize(scene.lights.size());
  f.exposure = exposure;
  return f;
}

/// Manipulations change a copy of the real depth and normals (docs/design.md section 6).
void Renderer::Impl::applyManipulations(const RenderScene& scene, const FrameInput& frame,
                                        FrameState& f) const {
  f.real = {frame.depth, frame.normals, frame.color, frame.regions};
  f.manipulated = cv::Mat::zeros(height, width, CV_8UC1);
  if (!scene.manipulations.empty()) {
    f.real.depth = frame.depth.clone();
    f.real.normals = frame.normals.clone();
    for (const auto& manip : scene.manipulations) {
      Heightfield field = manip.field;
      field.centre = (f.worldToCamera * manip.field.centre.homogeneous()).head<3>();
      field.up = (f.rotWorldToCamera * manip.field.up).normalized();
      cv::Mat mask;
      applyHeightfield(field, gbuffer.intrinsics(), f.real.depth, f.real.normals, &mask);
      f.manipulated |= mask;
    }
  }
  f.anyManipulated = cv::countNonZero(f.manipulated) > 0;
}

/// The real surfaces (manipulated for the G-Buffer, original for the shadows of real geometry
/// and the differential shading), the manipulation mask and new environment maps.
void Renderer::Impl::uploadPass(const RenderScene& scene, const FrameInput& frame,
                                const FrameState& f) {
  gl::uploadImage(manipulationMask.id(), f.manipulated);
  gl::uploadImage(realDepthOriginal.id(), frame.depth);
  gbuffer.setRealSurfaces(f.real, scene.realMaterials);
  gl::uploadImage(realNormalOriginal.id(), frame.normals);
  if (scene.environment.source == Environment::Source::Maps &&
      uploadedMaps != scene.environment.maps.get()) {
    environment.upload(*scene.environment.maps);
    uploadedMaps = scene.environment.maps.get();
  }
}

/// Two shadow-map layers per shadowed directional or spot light, fitted to the casters and
/// receivers of the frame, two cubes per shadowed point light (at most kMaxShadowedLights of
/// all three kinds together).
void Renderer::Impl::shadowPass(const RenderScene& scene, FrameState& f) {
  const ShadowBounds bounds =
      shadowBounds(f.draws, f.real.depth, f.manipulated, gbuffer.intrinsics());
  const int size = options.shadowMapSize;
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glEnable(GL_POLYGON_OFFSET_FILL);
  glPolygonOffset(1.5f, 2.0f);
  int nextLayer = 0, nextCube = 0;
  pointShadows.reserve(scene.lights, kMaxShadowedLights);
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    if (!l.shadows || l.type == Light::Type::Area ||
        (bounds.casters.empty() && !f.anyManipulated) ||
        nextLayer + nextCube >= 2 * kMaxShadowedLights) {
      continue;
    }
    if (l.type == Light::Type::Point) {
      const Eigen::Vector3f position = (f.worldToCamera * l.position.homogeneous()).head<3>();
      f.shadows[i] = {nextCube, PointShadowMaps::lightFrame(position),
                      pointShadows.normalOffsetPerMetre()};
      drawShadowLayers(scene, f, f.shadows[i].lightClipFromCamera,
                       {pointShadows.meshProgram(), pointShadows.realProgram()},
                       [&](int k) { pointShadows.beginCube(nextCube + k, l.range); });
      nextCube += 2;
      continue;
    }
    const Eigen::Vector3f travel = f.rotWorldToCamera * l.direction.normalized();
    ShadowSetup s = l.type == Light::Type::Directional
                        ? directionalShadow(travel, bounds, size)
                        : spotShadow((f.worldToCamera * l.position.homogeneous()).head<3>(), travel,
                                     l.outerAngle, l.range, size);
    s.layer = nextLayer;
    nextLayer += 2;
    drawShadowLayers(scene, f, s.lightClipFromCamera, {shadowMesh, shadowReal}, [&](int k) {
      const float one = 1.0f;
      glBindFramebuffer(GL_FRAMEBUFFER, shadowFbos[s.layer + k].id());
      glViewport(0, 0, size, size);
      glClearNamedFramebufferfv(shadowFbos[s.layer + k].id(), GL_DEPTH, 0, &one);
    });
    s.lightClipFromCamera = biasMatrix() * s.lightClipFromCamera;
    f.shadows[i] = s;
  }
  glDisable(GL_POLYGON_OFFSET_FILL);
  context.checkErrors("shadow maps");
}

/// Layer 0 (bound and cleared by beginLayer(0)): the virtual casters and the manipulated real
/// cells; layer 1: the original real geometry. The real geometry is the depth image drawn as a
/// mesh of grid cells.
void Renderer::Impl::drawShadowLayers(const RenderScene& scene, const FrameState& f,
                                      const Eigen::Matrix4f& lightClipFromCamera,
                                      const ShadowCasterPrograms& programs,
                                      const std::function<void(int)>& beginLayer) {
  const gl::Program &mesh = programs.mesh, &real = programs.real;
  beginLayer(0);
  mesh.use();
  for (std::size_t o = 0; o < f.draws.size(); ++o) {
    if (!scene.objects[o].castsShadows) continue;
    mesh.set("uLightClipFromObject",
             Eigen::Matrix4f(lightClipFromCamera * f.draws[o].objectToCamera));
    meshes->get(f.draws[o].mesh).draw();
  }
  const int step = options.realShadowGridStep;
  const Eigen::Vector2i cells((width - 1) / step, (height - 1) / step);
  real.use();
  gbuffer.bindRealSurfaces(real);
  glBindTextureUnit(kUnitManipulationMask, manipulationMask.id());
  real.set("uManipulationMask", static_cast<int>(kUnitManipulationMask));
  real.set("uDepthForShadow", static_cast<int>(kUnitRealDepth));
  real.set("uStep", step);
  glProgramUniform2i(real.id(), real.loc("uCells"), cells.x(), cells.y());
  real.set("uLightClipFromCamera", lightClipFromCamera);
  glBindVertexArray(emptyVao.id());
  if (f.anyManipulated) {
    // Into the virtual layer, still bound; pushed further back: it is noisy real geometry.
    glPolygonOffset(4.0f, 16.0f);
    real.set("uMaskMode", 1);
    glDrawArrays(GL_TRIANGLES, 0, 6 * cells.x() * cells.y());
    glPolygonOffset(1.5f, 2.0f);
  }
  beginLayer(1);
  glBindTextureUnit(kUnitDepthOriginal, realDepthOriginal.id());
  real.set("uDepthForShadow", static_cast<int>(kUnitDepthOriginal));
  real.set("uMaskMode", 0);
  glDrawArrays(GL_TRIANGLES, 0, 6 * cells.x() * cells.y());
}

void Renderer::Impl::gbufferPass(const FrameState& f) { gbuffer.fill(f.draws, options.softEdge); }

/// Deferred shading of the G-Buffer into the HDR target (virtual surfaces, differential shading
/// of real ones, the camera image as background) and the shadow AOV.
void Renderer::Impl::lightingPass(const RenderScene& scene, const FrameState& f) {
  glBindFramebuffer(GL_FRAMEBUFFER, lightingFbo.id());
  glViewport(0, 0, width, height);
  glDisable(GL_DEPTH_TEST);
  const gl::Program& p = lighting;
  p.use();
  gbuffer.bindRealSurfaces(p);
  const GBufferTextures g = gbuffer.textures();
  const std::pair<const char*, std::pair<GLuint, GLuint>> samplers[] = {
      {"uGb1", {kUnitGb1, g.gb1}},
      {"uGb2", {kUnitGb2, g.gb2}},
      {"uGb3", {kUnitGb3, g.gb3}},
      {"uGbDepth", {kUnitGbDepth, g.depth}},
      {"uGbCoverage", {kUnitCoverage, g.coverage}},
      {"uRealNormalOriginal", {kUnitNormalOriginal, realNormalOriginal.id()}},
      {"uShadowMaps", {kUnitShadow, shadowMaps.id()}},
      {"uAmbientOcclusion", {kUnitAmbientOcclusion, ambientOcclusion.texture()}}};
  for (const auto& [name, unit] : samplers) {
    glBindTextureUnit(unit.first, unit.second);
    p.set(name, static_cast<int>(unit.first));
  }
  const Environment& env = scene.environment;
  environment.bind(p, kUnitEnvSpecular, kUnitEnvIrradiance, kUnitDfg,
                   env.source == Environment::Source::Maps);
  pointShadows.bind(p, kUnitPointShadow);
  ltcTable.bind(p, kUnitLtc);
  p.set("uShadowMapTexel", 1.0f / static_cast<float>(options.shadowMapSize));
  p.set("uPcfRadius", options.pcfRadius);
  p.set("uShadowBias", options.shadowBias);
  // 1.5 cm per metre of depth: beyond the Kinect's depth noise at the grid step (docs/design.md
  // section 4 model).
  p.set("uRealCasterOffset", 0.015f);
  p.set("uDiffuseModel", options.burleyDiffuse ? 1 : 0);
  setCameraResponseUniforms(p, options.camera);
  p.set("uExposure", f.exposure);
  setLightUniforms(p, scene, f);
  p.set("uEnvironment", environmentIndex(env.source));
  p.set("uAmbient", env.radiance);
  p.set("uEnvironmentIntensity", env.intensity);
  p.set("uCameraToWorldRotation", Eigen::Matrix3f(f.rotWorldToCamera.transpose()));
  p.set("uCameraLods", std::floor(std::log2(static_cast<float>(std::max(width, height)))));
  glBindVertexArray(emptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  context.checkErrors("lighting");
}

/// The lights in the camera frame, with their shadow maps.
void Renderer::Impl::setLightUniforms(const gl::Program& p, const RenderScene& scene,
                                      const FrameState& f) const {
  p.set("uLightCount", static_cast<int>(scene.lights.size()));
  for (std::size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& l = scene.lights[i];
    auto name = [&](const char* base) {
      static thread_local std::string s;
      s = std::string(base) + "[" + std::to_string(i) + "]";
      return s.c_str();
    };
    const Eigen::Vector3f direction = f.rotWorldToCamera * l.direction.normalized();
    p.set(name("uLightType"), lightTypeIndex(l.type));
    if (l.type == Light::Type::Area) {
      const Eigen::Matrix3f frame = frameAlong(direction);
      p.set(name("uLightAxisU"), Eigen::Vector3f(0.5f * l.size.x() * frame.row(0).transpose()));
      p.set(name("uLightAxisV"), Eigen::Vector3f(0.5f * l.size.y() * frame.row(1).transpose()));
    }
    p.set(name("uLightColor"), Eigen::Vector3f(l.color * l.intensity));
    p.set(name("uLightDirection"), direction);
    p.set(name("uLightPosition"),
          Eigen::Vector3f((f.worldToCamera * l.position.homogeneous()).head<3>()));
    p.set(name("uLightRange"), l.range);
    const float cosOuter = std::cos(l.outerAngle), cosInner = std::cos(l.innerAngle);
    const float scale = 1.0f / std::max(cosInner - cosOuter, 1e-4f);
    p.set(name("uLightSpot"), Eigen::Vector2f(scale, -cosOuter * scale));
    p.set(name("uLightShadowLayer"), f.shadows[i].layer);
    p.set(name("uLightShadowMatrix"), f.shadows[i].lightClipFromCamera);
    p.set(name("uLightShadowOffset"), f.shadows[i].normalOffset);
  }
}

/// The exposure of the next frame (adaptExposure) from the luminance of this frame's virtual
/// pixels. Real pixels are the camera image passed through the inverse of the same exposure, so
/// they cannot tell the exposure anything (and would make it run away).
void Renderer::Impl::exposurePass() {
  const cv::Size size(width, height);
  const cv::Mat radiance = gl::readImage(hdr.id(), size, CV_32FC4);
  const cv::Mat coverage = gl::readImage(gbuffer.textures().coverage, size, CV_8UC1);
  std::vector<float> luminance;
  for (int y = 0; y < height; y += kHistogramStride) {
    for (int x = 0; x < width; x += kHistogramStride) {
      if (coverage.at<std::uint8_t>(y, x) < 128) continue;
      const cv::Vec4f c = radiance.at<cv::Vec4f>(y, x);
      luminance.push_back(luminance709(c[0], c[1], c[2]));
    }
  }
  exposure = adaptExposure(luminance, exposure, options.exposure);
}

/// HDR to display sRGB with this frame's exposure; returns the LDR texture.
GLuint Renderer::Impl::toneMapPass(float frameExposure) {
  glBindFramebuffer(GL_FRAMEBUFFER, tonemapFbo.id());
  tonemap.use();
  glBindTextureUnit(0, hdr.id());
  tonemap.set("uHdr", 0);
  setCameraResponseUniforms(tonemap, options.camera);
  tonemap.set("uExposure", frameExposure);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  return ldr.id();
}

/// FXAA on the LDR image, guided by the virtual coverage; returns the anti-aliased texture.
GLuint Renderer::Impl::fxaaPass() {
  glBindFramebuffer(GL_FRAMEBUFFER, fxaaFbo.id());
  fxaa.use();
  glBindTextureUnit(0, ldr.id());
  glBindTextureUnit(1, gbuffer.textures().coverage);
  fxaa.set("uLdr", 0);
  fxaa.set("uCoverage", 1);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  return ldrAa.id();
}

/// The final image and, with `aovs`, the HDR image, the shadow factor, the G-Buffer channels and
/// the virtual mask.
void Renderer::Impl::readbackPass(GLuint finalTexture, bool aovs, RenderOutput& out) const {
  const cv::Size size(width, height);
  cv::cvtColor(gl::readImage(finalTexture, size, CV_8UC4), out.image, cv::COLOR_RGBA2RGB);
  if (!aovs) return;
  cv::cvtColor(gl::readImage(hdr.id(), size, CV_32FC4), out.hdr, cv::COLOR_RGBA2RGB);
  out.shadow = gl::readImage(shadowAov.id(), size, CV_8UC1);
  const GBufferImages g = gbuffer.download();
  out.virtualMask = cv::Mat::zeros(size, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (g.materialId.at<std::uint8_t>(y, x) >= kFirstVirtualMaterialId &&
          g.coverage.at<float>(y, x) >= 0.5f) {
        out.virtualMask.at<std::uint8_t>(y, x) = 255;
      }
    }
  }
  out.normal = g.normal;
  out.depth = g.depth;
  out.albedo = g.albedo;
  if (options.ambientOcclusion.enabled) out.ao = ambientOcclusion.appliedAo(g.materialId);
}

}  // namespace geomr
