// G-Buffer targets, real-surface upload and the fill passes (docs/design.md section 6).

#include "geomr/gbuffer/gbuffer.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/gbuffer/gbuffer_textures.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/gl/mesh_cache.hpp"
#include "geomr/gl/texture_io.hpp"

namespace geomr {

// --- octahedral encoding (mirror of common.glsl) -----------------------------------------------

namespace {
Eigen::Vector2f octWrap(const Eigen::Vector2f& v) {
  return Eigen::Vector2f((1.0f - std::abs(v.y())) * (v.x() >= 0.0f ? 1.0f : -1.0f),
                         (1.0f - std::abs(v.x())) * (v.y() >= 0.0f ? 1.0f : -1.0f));
}
}  // namespace

std::array<std::uint8_t, 3> encodeNormal24(const Eigen::Vector3f& n0) {
  const Eigen::Vector3f n = n0 / n0.cwiseAbs().sum();
  Eigen::Vector2f e = n.z() >= 0.0f ? Eigen::Vector2f(n.x(), n.y()) : octWrap({n.x(), n.y()});
  auto q = [](float c) {
    return static_cast<std::uint32_t>(
        std::lround(std::clamp(c * 0.5f + 0.5f, 0.0f, 1.0f) * 4095.0f));
  };
  const std::uint32_t qx = q(e.x()), qy = q(e.y());
  return {static_cast<std::uint8_t>(qx >> 4),
          static_cast<std::uint8_t>(((qx & 15u) << 4) | (qy >> 8)),
          static_cast<std::uint8_t>(qy & 255u)};
}

Eigen::Vector3f decodeNormal24(const std::array<std::uint8_t, 3>& b) {
  const std::uint32_t qx = (static_cast<std::uint32_t>(b[0]) << 4) | (b[1] >> 4);
  const std::uint32_t qy = ((static_cast<std::uint32_t>(b[1]) & 15u) << 8) | b[2];
  const Eigen::Vector2f e(qx / 4095.0f * 2.0f - 1.0f, qy / 4095.0f * 2.0f - 1.0f);
  Eigen::Vector3f n(e.x(), e.y(), 1.0f - std::abs(e.x()) - std::abs(e.y()));
  const float t = std::max(-n.z(), 0.0f);
  n.x() += n.x() >= 0.0f ? -t : t;
  n.y() += n.y() >= 0.0f ? -t : t;
  return n.normalized();
}

// --- GL state ----------------------------------------------------------------------------------

struct GBuffer::Impl {
  GlContext* context = nullptr;
  CameraIntrinsics k;
  ClipRange range;
  Eigen::Matrix4f clipFromCamera;
  int width = 0, height = 0;

  gl::Texture gb1, gb2, gb3, depth, coverage, zbuffer;  // the targets
  gl::Framebuffer fbo;
  gl::Texture realDepth, realNormal, cameraColor, regions;  // real_surface.glsl inputs
  std::vector<Eigen::Vector4f> regionColorRoughness, regionParams;
  gl::Program realProgram, virtualProgram;
  gl::VertexArray emptyVao;
  std::shared_ptr<gl::MeshCache> meshes;
  std::map<std::string, gl::Texture> textures;  ///< base colour maps by file

  const gl::Texture& baseColorTexture(const std::string& file);
};

void GBuffer::bindRealSurfaces(const gl::Program& p) const {
  const Impl& s = *mImpl;
  glBindTextureUnit(kUnitRealDepth, s.realDepth.id());
  glBindTextureUnit(kUnitRealNormal, s.realNormal.id());
  glBindTextureUnit(kUnitCameraColor, s.cameraColor.id());
  glBindTextureUnit(kUnitRegions, s.regions.id());
  p.set("uRealDepth", static_cast<int>(kUnitRealDepth));
  p.set("uRealNormal", static_cast<int>(kUnitRealNormal));
  p.set("uCameraColor", static_cast<int>(kUnitCameraColor));
  p.set("uRegions", static_cast<int>(kUnitRegions));
  const CameraIntrinsics& k = s.k;
  p.set("uIntrinsics", Eigen::Vector4f(static_cast<float>(k.fx), static_cast<float>(k.fy),
                                       static_cast<float>(k.cx), static_cast<float>(k.cy)));
  const float n = s.range.nearZ, f = s.range.farZ;
  p.set("uDepthMapping", Eigen::Vector2f((f + n) / (f - n), 2.0f * f * n / (f - n)));
  const GLint a = p.loc("uRegionColorRoughness[0]"), b = p.loc("uRegionParams[0]");
  const auto count = static_cast<GLsizei>(s.regionColorRoughness.size());
  if (a >= 0) glProgramUniform4fv(p.id(), a, count, s.regionColorRoughness.data()->data());
  if (b >= 0) glProgramUniform4fv(p.id(), b, count, s.regionParams.data()->data());
}

GBufferTextures GBuffer::textures() const {
  const Impl& s = *mImpl;
  return {s.gb1.id(), s.gb2.id(), s.gb3.id(), s.depth.id(), s.coverage.id()};
}

GBuffer::GBuffer(GlContext& context, const CameraIntrinsics& k, const ClipRange& range,
                 std::shared_ptr<gl::MeshCache> meshes)
    : mImpl(std::make_unique<Impl>()) {
  k.validate("G-Buffer camera");
  if (k.hasDistortion()) throw PreconditionError("GBuffer: intrinsics with distortion");
  if (!(range.nearZ > 0.0f) || !(range.farZ > range.nearZ)) {
    throw PreconditionError("GBuffer: 0 < near < far required");
  }
  Impl& s = *mImpl;
  s.context = &context;
  s.k = k;
  s.range = range;
  s.clipFromCamera = clipFromCamera(k, range);
  s.width = k.width;
  s.height = k.height;
  s.gb1 = gl::makeTexture2D(GL_RGBA8, k.width, k.height);
  s.gb2 = gl::makeTexture2D(GL_RGBA8, k.width, k.height);
  s.gb3 = gl::makeTexture2D(GL_RGBA8, k.width, k.height);
  s.depth = gl::makeTexture2D(GL_R32F, k.width, k.height);
  s.coverage = gl::makeTexture2D(GL_R8, k.width, k.height);
  s.zbuffer = gl::makeTexture2D(GL_DEPTH_COMPONENT32F, k.width, k.height);
  s.fbo = gl::makeFramebuffer({s.gb1.id(), s.gb2.id(), s.gb3.id(), s.depth.id(), s.coverage.id()},
                              s.zbuffer.id());
  s.realDepth = gl::makeTexture2D(GL_R32F, k.width, k.height);
  s.realNormal = gl::makeTexture2D(GL_RGB32F, k.width, k.height);
  s.cameraColor = gl::makeTexture2D(GL_SRGB8_ALPHA8, k.width, k.height,
                                    gl::fullMipLevels(k.width, k.height), true);
  s.regions = gl::makeTexture2D(GL_R8UI, k.width, k.height);
  s.regionColorRoughness.assign(64, Eigen::Vector4f(1, 1, 1, 0.8f));
  s.regionParams.assign(64, Eigen::Vector4f(0.5f, 0.0f, 0.0f, 0.0f));
  const std::vector<gl::ShaderLookup> lookups = {gl::gbufferShaderSource, gl::commonShaderSource};
  s.realProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "gbuffer_real.frag"}});
  s.virtualProgram = gl::Program(lookups, {{GL_VERTEX_SHADER, "gbuffer_virtual.vert"},
                                           {GL_FRAGMENT_SHADER, "gbuffer_virtual.frag"}});
  s.emptyVao = gl::makeEmptyVertexArray();
  s.meshes = meshes ? std::move(meshes) : std::make_shared<gl::MeshCache>();
  context.checkErrors("G-Buffer creation");
}

GBuffer::~GBuffer() = default;

const CameraIntrinsics& GBuffer::intrinsics() const { return mImpl->k; }

void GBuffer::setRealSurfaces(const RealSurfaceInput& real,
                              const std::vector<RealMaterial>& materials) {
  Impl& s = *mImpl;
  const cv::Size size(s.width, s.height);
  constexpr const char* who = "GBuffer::setRealSurfaces";
  requireImage(real.depth, CV_32FC1, size, who, "depth");
  requireImage(real.normals, CV_32FC3, size, who, "normals");
  requireImage(real.color, CV_8UC3, size, who, "color");
  requireOptionalImage(real.regions, CV_8UC1, size, who, "regions");
  if (materials.empty() || materials.size() > static_cast<std::size_t>(kMaxRealRegions)) {
    throw PreconditionError("GBuffer::setRealSurfaces: 1 to 63 region materials expected");
  }
  gl::uploadImage(s.realDepth.id(), real.depth);
  gl::uploadImage(s.realNormal.id(), real.normals);
  gl::uploadImage(s.cameraColor.id(), real.color);
  glGenerateTextureMipmap(s.cameraColor.id());
  const cv::Mat regions = real.regions.empty() ? cv::Mat::zeros(size, CV_8UC1) : real.regions;
  gl::uploadIntegerImage(s.regions.id(), regions);
  for (std::size_t i = 0; i < s.regionColorRoughness.size(); ++i) {
    const RealMaterial& m = materials[std::min(i, materials.size() - 1)];
    m.material.validate("real surface material " + std::to_string(i));
    s.regionColorRoughness[i] << m.material.baseColor, m.material.roughness;
    s.regionParams[i] << m.material.reflectance, m.material.metalness, m.relight ? 1.0f : 0.0f,
        0.0f;
  }
  s.context->checkErrors("real-surface upload");
}

const gl::Texture& GBuffer::Impl::baseColorTexture(const std::string& file) {
  auto it = textures.find(file);
  if (it != textures.end()) return it->second;
  cv::Mat bgr = cv::imread(file, cv::IMREAD_COLOR);
  if (bgr.empty()) throw InputError("texture file '" + file + "' is missing or unreadable");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  gl::Texture t = gl::makeTexture2D(GL_SRGB8_ALPHA8, rgb.cols, rgb.rows,
                                    gl::fullMipLevels(rgb.cols, rgb.rows), true);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_T, GL_REPEAT);
  gl::uploadImage(t.id(), rgb);
  glGenerateTextureMipmap(t.id());
  return textures.emplace(file, std::move(t)).first->second;
}

void GBuffer::fill(const std::vector<VirtualDraw>& objects, float softEdgeMetres) {
  Impl& s = *mImpl;
  if (objects.size() > static_cast<std::size_t>(kMaxVirtualObjects)) {
    throw PreconditionError("GBuffer::fill: at most 192 virtual objects");
  }
  if (!(softEdgeMetres > 0.0f)) throw PreconditionError("GBuffer::fill: soft edge must be > 0");
  glBindFramebuffer(GL_FRAMEBUFFER, s.fbo.id());
  glViewport(0, 0, s.width, s.height);
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  const float zero[4] = {0, 0, 0, 0};
  for (GLint i = 0; i < 5; ++i) glClearNamedFramebufferfv(s.fbo.id(), GL_COLOR, i, zero);
  const float one = 1.0f;
  glClearNamedFramebufferfv(s.fbo.id(), GL_DEPTH, 0, &one);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);

  s.realProgram.use();
  bindRealSurfaces(s.realProgram);
  glBindVertexArray(s.emptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);

  const gl::Program& p = s.virtualProgram;
  p.use();
  bindRealSurfaces(p);
  p.set("uClipFromCamera", s.clipFromCamera);
  p.set("uSoftEdge", softEdgeMetres);
  constexpr GLuint kUnitBaseColorMap = kFirstFreeTextureUnit;
  p.set("uBaseColorMap", static_cast<int>(kUnitBaseColorMap));
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const VirtualDraw& o = objects[i];
    if (!o.mesh) throw PreconditionError("GBuffer::fill: object without mesh");
    o.material.validate("virtual object " + std::to_string(i));
    p.set("uObjectToCamera", o.objectToCamera);
    const Eigen::Matrix3f normalMatrix =
        o.objectToCamera.topLeftCorner<3, 3>().inverse().transpose();
    p.set("uNormalToCamera", normalMatrix);
    p.set("uBaseColor", o.material.baseColor);
    p.set("uRoughness", o.material.roughness);
    p.set("uReflectance", o.material.reflectance);
    p.set("uMetalness", o.material.metalness);
    glProgramUniform1ui(p.id(), p.loc("uMaterialId"),
                        static_cast<GLuint>(kFirstVirtualMaterialId + i));
    const std::string& map =
        !o.material.baseColorMap.empty() ? o.material.baseColorMap : o.mesh->baseColorMap;
    p.set("uHasBaseColorMap", map.empty() ? 0 : 1);
    if (!map.empty()) glBindTextureUnit(kUnitBaseColorMap, s.baseColorTexture(map).id());
    p.set("uUvTransform", Eigen::Vector4f(o.material.tiling.x(), o.material.tiling.y(),
                                          o.material.offset.x(), o.material.offset.y()));
    s.meshes->get(o.mesh).draw();
  }
  s.meshes->prune();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  s.context->checkErrors("G-Buffer fill");
}

GBufferImages GBuffer::download() const {
  const Impl& s = *mImpl;
  const cv::Size size(s.width, s.height);
  const cv::Mat gb1 = gl::readImage(s.gb1.id(), size, CV_8UC4);
  const cv::Mat gb2 = gl::readImage(s.gb2.id(), size, CV_8UC4);
  const cv::Mat gb3 = gl::readImage(s.gb3.id(), size, CV_8UC4);
  GBufferImages out;
  out.depth = gl::readImage(s.depth.id(), size, CV_32FC1);
  out.coverage = gl::readImage(s.coverage.id(), size, CV_32FC1);
  out.normal = cv::Mat::zeros(size, CV_32FC3);
  out.roughness = cv::Mat::zeros(size, CV_32FC1);
  out.albedo = cv::Mat(size, CV_8UC3);
  out.f0 = cv::Mat(size, CV_8UC3);
  out.materialId = cv::Mat(size, CV_8UC1);
  for (int y = 0; y < s.height; ++y) {
    for (int x = 0; x < s.width; ++x) {
      const auto a = gb1.at<cv::Vec4b>(y, x), b = gb2.at<cv::Vec4b>(y, x),
                 c = gb3.at<cv::Vec4b>(y, x);
      out.materialId.at<std::uint8_t>(y, x) = b[3];
      out.albedo.at<cv::Vec3b>(y, x) = {b[0], b[1], b[2]};
      out.f0.at<cv::Vec3b>(y, x) = {c[0], c[1], c[2]};
      if (b[3] == 0) continue;
      const Eigen::Vector3f n = decodeNormal24({a[0], a[1], a[2]});
      out.normal.at<cv::Vec3f>(y, x) = {n.x(), n.y(), n.z()};
      out.roughness.at<float>(y, x) = a[3] / 255.0f;
    }
  }
  return out;
}

}  // namespace geomr
