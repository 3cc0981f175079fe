// G-Buffer targets, real-surface upload and the fill passes (docs/design.md section 6).

#include "geomr/gbuffer/gbuffer.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer_gl.hpp"
#include "geomr/gl/gl_context.hpp"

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

// --- meshes on the GPU -------------------------------------------------------------------------

void GpuMesh::draw() const {
  glBindVertexArray(vao.id());
  glDrawElements(GL_TRIANGLES, indexCount, GL_UNSIGNED_INT, nullptr);
}

const GpuMesh& MeshCache::get(const std::shared_ptr<const Mesh>& mesh) {
  auto it = mEntries.find(mesh.get());
  if (it != mEntries.end() && !it->second.mesh.expired()) return it->second.gpu;
  std::vector<float> interleaved;
  interleaved.reserve(mesh->positions.size() * 8);
  for (std::size_t i = 0; i < mesh->positions.size(); ++i) {
    const auto& p = mesh->positions[i];
    const auto& n = mesh->normals[i];
    const auto& t = mesh->uvs[i];
    interleaved.insert(interleaved.end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z(), t.x(), t.y()});
  }
  Entry e;
  e.mesh = mesh;
  e.gpu.vertices = gl::makeBuffer(interleaved.size() * sizeof(float), interleaved.data());
  e.gpu.indices =
      gl::makeBuffer(mesh->indices.size() * sizeof(std::uint32_t), mesh->indices.data());
  e.gpu.indexCount = static_cast<GLsizei>(mesh->indices.size());
  GLuint vao = 0;
  glCreateVertexArrays(1, &vao);
  e.gpu.vao = gl::VertexArray(vao);
  glVertexArrayVertexBuffer(vao, 0, e.gpu.vertices.id(), 0, 8 * sizeof(float));
  glVertexArrayElementBuffer(vao, e.gpu.indices.id());
  for (GLuint a = 0; a < 3; ++a) {
    glEnableVertexArrayAttrib(vao, a);
    glVertexArrayAttribFormat(vao, a, a == 2 ? 2 : 3, GL_FLOAT, GL_FALSE,
                              (a == 0   ? 0
                               : a == 1 ? 3
                                        : 6) *
                                  sizeof(float));
    glVertexArrayAttribBinding(vao, a, 0);
  }
  mEntries[mesh.get()] = std::move(e);
  return mEntries[mesh.get()].gpu;
}

void MeshCache::prune() {
  for (auto it = mEntries.begin(); it != mEntries.end();) {
    it = it->second.mesh.expired() ? mEntries.erase(it) : std::next(it);
  }
}

// --- state -------------------------------------------------------------------------------------

void GBufferState::bindRealSurfaces(const gl::Program& p) const {
  glBindTextureUnit(kUnitRealDepth, realDepth.id());
  glBindTextureUnit(kUnitRealNormal, realNormal.id());
  glBindTextureUnit(kUnitCameraColor, cameraColor.id());
  glBindTextureUnit(kUnitRegions, regions.id());
  p.set("uRealDepth", static_cast<int>(kUnitRealDepth));
  p.set("uRealNormal", static_cast<int>(kUnitRealNormal));
  p.set("uCameraColor", static_cast<int>(kUnitCameraColor));
  p.set("uRegions", static_cast<int>(kUnitRegions));
  p.set("uIntrinsics", Eigen::Vector4f(static_cast<float>(k.fx), static_cast<float>(k.fy),
                                       static_cast<float>(k.cx), static_cast<float>(k.cy)));
  const float n = range.nearZ, f = range.farZ;
  p.set("uDepthMapping", Eigen::Vector2f((f + n) / (f - n), 2.0f * f * n / (f - n)));
  const GLint a = p.loc("uRegionColorRoughness[0]"), b = p.loc("uRegionParams[0]");
  const auto count = static_cast<GLsizei>(regionColorRoughness.size());
  if (a >= 0) glProgramUniform4fv(p.id(), a, count, regionColorRoughness.data()->data());
  if (b >= 0) glProgramUniform4fv(p.id(), b, count, regionParams.data()->data());
}

GBuffer::GBuffer(GlContext& context, const CameraIntrinsics& k, const ClipRange& range)
    : mState(std::make_unique<GBufferState>()) {
  k.validate("G-Buffer camera");
  if (k.hasDistortion()) throw PreconditionError("GBuffer: intrinsics with distortion");
  if (!(range.nearZ > 0.0f) || !(range.farZ > range.nearZ)) {
    throw PreconditionError("GBuffer: 0 < near < far required");
  }
  GBufferState& s = *mState;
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
  const int levels = 1 + static_cast<int>(std::floor(std::log2(std::max(k.width, k.height))));
  s.realDepth = gl::makeTexture2D(GL_R32F, k.width, k.height);
  s.realNormal = gl::makeTexture2D(GL_RGB32F, k.width, k.height);
  s.cameraColor = gl::makeTexture2D(GL_SRGB8_ALPHA8, k.width, k.height, levels, true);
  s.regions = gl::makeTexture2D(GL_R8UI, k.width, k.height);
  s.regionColorRoughness.assign(64, Eigen::Vector4f(1, 1, 1, 0.8f));
  s.regionParams.assign(64, Eigen::Vector4f(0.5f, 0.0f, 0.0f, 0.0f));
  const std::vector<gl::ShaderLookup> lookups = {gl::gbufferShaderSource, gl::commonShaderSource};
  s.realProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "gbuffer_real.frag"}});
  s.virtualProgram = gl::Program(lookups, {{GL_VERTEX_SHADER, "gbuffer_virtual.vert"},
                                           {GL_FRAGMENT_SHADER, "gbuffer_virtual.frag"}});
  s.emptyVao = gl::makeEmptyVertexArray();
  context.checkErrors("G-Buffer creation");
}

GBuffer::~GBuffer() = default;

const CameraIntrinsics& GBuffer::intrinsics() const { return mState->k; }
const ClipRange& GBuffer::clipRange() const { return mState->range; }
GBufferState& GBuffer::state() { return *mState; }
const GBufferState& GBuffer::state() const { return *mState; }

namespace {
void upload(GLuint texture, const cv::Mat& image, GLenum format, GLenum type) {
  const cv::Mat c = image.isContinuous() ? image : image.clone();
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage2D(texture, 0, 0, 0, c.cols, c.rows, format, type, c.data);
}
}  // namespace

void GBuffer::setRealSurfaces(const RealSurfaceInput& real,
                              const std::vector<RealMaterial>& materials) {
  GBufferState& s = *mState;
  const cv::Size size(s.width, s.height);
  auto check = [&](const cv::Mat& m, int type, const char* what, bool optional) {
    if (optional && m.empty()) return;
    if (m.type() != type || m.size() != size) {
      throw PreconditionError(std::string("GBuffer::setRealSurfaces: ") + what +
                              " must be of the G-Buffer's size and type");
    }
  };
  check(real.depth, CV_32FC1, "depth", false);
  check(real.normals, CV_32FC3, "normals", false);
  check(real.color, CV_8UC3, "color", false);
  check(real.regions, CV_8UC1, "regions", true);
  if (materials.empty() || materials.size() > static_cast<std::size_t>(kMaxRealRegions)) {
    throw PreconditionError("GBuffer::setRealSurfaces: 1 to 63 region materials expected");
  }
  upload(s.realDepth.id(), real.depth, GL_RED, GL_FLOAT);
  upload(s.realNormal.id(), real.normals, GL_RGB, GL_FLOAT);
  upload(s.cameraColor.id(), real.color, GL_RGB, GL_UNSIGNED_BYTE);
  glGenerateTextureMipmap(s.cameraColor.id());
  const cv::Mat regions = real.regions.empty() ? cv::Mat::zeros(size, CV_8UC1) : real.regions;
  upload(s.regions.id(), regions, GL_RED_INTEGER, GL_UNSIGNED_BYTE);
  for (std::size_t i = 0; i < s.regionColorRoughness.size(); ++i) {
    const RealMaterial& m = materials[std::min(i, materials.size() - 1)];
    m.material.validate("real surface material " + std::to_string(i));
    s.regionColorRoughness[i] << m.material.baseColor, m.material.roughness;
    s.regionParams[i] << m.material.reflectance, m.material.metalness, m.relight ? 1.0f : 0.0f,
        0.0f;
  }
  s.context->checkErrors("real-surface upload");
}

namespace {
const gl::Texture& baseColorTexture(GBufferState& s, const std::string& file) {
  auto it = s.textures.find(file);
  if (it != s.textures.end()) return it->second;
  cv::Mat bgr = cv::imread(file, cv::IMREAD_COLOR);
  if (bgr.empty()) throw InputError("texture file '" + file + "' is missing or unreadable");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  const int levels = 1 + static_cast<int>(std::floor(std::log2(std::max(rgb.cols, rgb.rows))));
  gl::Texture t = gl::makeTexture2D(GL_SRGB8_ALPHA8, rgb.cols, rgb.rows, levels, true);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_S, GL_REPEAT);
  glTextureParameteri(t.id(), GL_TEXTURE_WRAP_T, GL_REPEAT);
  upload(t.id(), rgb, GL_RGB, GL_UNSIGNED_BYTE);
  glGenerateTextureMipmap(t.id());
  return s.textures.emplace(file, std::move(t)).first->second;
}
}  // namespace

void GBuffer::fill(const std::vector<VirtualDraw>& objects, float softEdgeMetres) {
  GBufferState& s = *mState;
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
  s.bindRealSurfaces(s.realProgram);
  glBindVertexArray(s.emptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);

  const gl::Program& p = s.virtualProgram;
  p.use();
  s.bindRealSurfaces(p);
  p.set("uClipFromCamera", s.clipFromCamera);
  p.set("uSoftEdge", softEdgeMetres);
  p.set("uBaseColorMap", 4);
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
    if (!map.empty()) glBindTextureUnit(4, baseColorTexture(s, map).id());
    p.set("uUvTransform", Eigen::Vector4f(o.material.tiling.x(), o.material.tiling.y(),
                                          o.material.offset.x(), o.material.offset.y()));
    s.meshes.get(o.mesh).draw();
  }
  s.meshes.prune();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  s.context->checkErrors("G-Buffer fill");
}

namespace {
cv::Mat readTexture(GLuint t, int w, int h, int type, GLenum format, GLenum glType) {
  cv::Mat m(h, w, type);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glGetTextureImage(t, 0, format, glType, static_cast<GLsizei>(m.total() * m.elemSize()), m.data);
  return m;
}
}  // namespace

GBufferImages GBuffer::download() const {
  const GBufferState& s = *mState;
  const int w = s.width, h = s.height;
  const cv::Mat gb1 = readTexture(s.gb1.id(), w, h, CV_8UC4, GL_RGBA, GL_UNSIGNED_BYTE);
  const cv::Mat gb2 = readTexture(s.gb2.id(), w, h, CV_8UC4, GL_RGBA, GL_UNSIGNED_BYTE);
  const cv::Mat gb3 = readTexture(s.gb3.id(), w, h, CV_8UC4, GL_RGBA, GL_UNSIGNED_BYTE);
  GBufferImages out;
  out.depth = readTexture(s.depth.id(), w, h, CV_32FC1, GL_RED, GL_FLOAT);
  out.coverage = readTexture(s.coverage.id(), w, h, CV_32FC1, GL_RED, GL_FLOAT);
  out.normal = cv::Mat::zeros(h, w, CV_32FC3);
  out.roughness = cv::Mat::zeros(h, w, CV_32FC1);
  out.albedo = cv::Mat(h, w, CV_8UC3);
  out.f0 = cv::Mat(h, w, CV_8UC3);
  out.materialId = cv::Mat(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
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
