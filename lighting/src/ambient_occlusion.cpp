// Ground-truth-based ambient occlusion over the differential G-Buffer (docs/design.md section 7):
// the samples (real depths, virtual depth extent), the horizon search, the depth-aware upsample.

#include "ambient_occlusion.hpp"

#include <cmath>
#include <string>

#include "geomr/core/error.hpp"
#include "geomr/gl/mesh_cache.hpp"
#include "geomr/gl/texture_io.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

// Texture units of the passes besides real_surface.glsl's.
constexpr GLuint kUnitGb1 = kFirstFreeTextureUnit, kUnitGb2 = 5, kUnitGbDepth = 6,
                 kUnitDepthOriginal = 7, kUnitNormalOriginal = 8, kUnitSamples = 9, kUnitLowAo = 10;
// Open virtual surfaces (planes, single-sided meshes) occlude as if this thick, metres.
constexpr float kMinVirtualThickness = 0.02f;
// The virtual extent where there is no virtual surface (gtao.frag's kNoVirtual is below it).
constexpr float kNoVirtual = 1e30f;

void bindTextures(const gl::Program& p,
                  std::initializer_list<std::pair<const char*, std::pair<GLuint, GLuint>>> units) {
  for (const auto& [name, unit] : units) {
    glBindTextureUnit(unit.first, unit.second);
    p.set(name, static_cast<int>(unit.first));
  }
}

}  // namespace

void AmbientOcclusionOptions::validate() const {
  if (!(radius > 0.0f && radius <= 10.0f)) {
    throw PreconditionError("AmbientOcclusionOptions: radius must be in (0, 10] metres, got " +
                            std::to_string(radius));
  }
  if (directions < 1 || directions > 16) {
    throw PreconditionError("AmbientOcclusionOptions: directions must be in [1, 16], got " +
                            std::to_string(directions));
  }
  if (steps < 1 || steps > 32) {
    throw PreconditionError("AmbientOcclusionOptions: steps must be in [1, 32], got " +
                            std::to_string(steps));
  }
  if (!(intensity >= 0.0f && intensity <= 1.0f)) {
    throw PreconditionError("AmbientOcclusionOptions: intensity must be in [0, 1], got " +
                            std::to_string(intensity));
  }
}

AmbientOcclusion::AmbientOcclusion(const CameraIntrinsics& k, const ClipRange& clip,
                                   const AmbientOcclusionOptions& options,
                                   std::shared_ptr<gl::MeshCache> meshes)
    : mOptions(options),
      mMeshes(std::move(meshes)),
      mWidth(k.width),
      mHeight(k.height),
      mScale(options.halfResolution ? 2 : 1),
      mLowWidth((k.width + mScale - 1) / mScale),
      mLowHeight((k.height + mScale - 1) / mScale) {
  // The virtual extent is drawn at the AO resolution: AO pixel i is full-resolution pixel
  // mScale * i, so the focal lengths and the principal point scale by 1 / mScale.
  const double s = 1.0 / mScale;
  mClipFromCamera = clipFromCamera(
      CameraIntrinsics::fromFocal(mLowWidth, mLowHeight, k.fx * s, k.fy * s, k.cx * s, k.cy * s),
      clip);
  mAo = gl::makeTexture2D(GL_RG16F, mWidth, mHeight);
  const float ones[2] = {1.0f, 1.0f};
  glClearTexImage(mAo.id(), 0, GL_RG, GL_FLOAT, ones);
  if (!options.enabled) return;
  mLowAo = gl::makeTexture2D(GL_RGBA16F, mLowWidth, mLowHeight);
  mSamples = gl::makeTexture2D(GL_RGBA32F, mLowWidth, mLowHeight);
  mSamplesFbo = gl::makeFramebuffer({mSamples.id()}, 0);
  mLowFbo = gl::makeFramebuffer({mLowAo.id()}, 0);
  const std::vector<gl::ShaderLookup> lookups = {gl::lightingShaderSource, gl::gbufferShaderSource,
                                                 gl::commonShaderSource};
  mRealDepthProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "ao_extent.frag"}},
      "#define REAL_DEPTHS\n");
  mExtentProgram = gl::Program(lookups, {{GL_VERTEX_SHADER, "gbuffer_virtual.vert"},
                                         {GL_FRAGMENT_SHADER, "ao_extent.frag"}});
  mGtaoProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "gtao.frag"}});
  mUpsampleProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "ao_upsample.frag"}});
  mEmptyVao = gl::makeEmptyVertexArray();
}

void AmbientOcclusion::render(const GBuffer& gbuffer, const std::vector<VirtualDraw>& draws,
                              GLuint realDepthOriginal, GLuint realNormalOriginal) {
  if (!mOptions.enabled) return;
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  gatherSamples(gbuffer, draws, realDepthOriginal);
  horizonSearch(gbuffer, realNormalOriginal);
  upsample(gbuffer);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

/// What the horizon search samples, one texel per AO pixel: the real depths after and before
/// manipulation (a full-screen pass), then the nearest (x) and negated farthest (y) camera z of
/// the virtual surfaces by min blending, ignoring the real depth: hidden virtual geometry still
/// occludes.
void AmbientOcclusion::gatherSamples(const GBuffer& gbuffer, const std::vector<VirtualDraw>& draws,
                                     GLuint realDepthOriginal) {
  glBindFramebuffer(GL_FRAMEBUFFER, mSamplesFbo.id());
  glViewport(0, 0, mLowWidth, mLowHeight);
  const gl::Program& real = mRealDepthProgram;
  real.use();
  gbuffer.bindRealSurfaces(real);
  bindTextures(real, {{"uRealDepthOriginal", {kUnitDepthOriginal, realDepthOriginal}}});
  real.set("uNoVirtual", kNoVirtual);
  real.set("uScale", mScale);
  glBindVertexArray(mEmptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  if (draws.empty()) return;
  glEnablei(GL_BLEND, 0);
  glBlendEquation(GL_MIN);
  glColorMaski(0, GL_TRUE, GL_TRUE, GL_FALSE, GL_FALSE);
  const gl::Program& p = mExtentProgram;
  p.use();
  p.set("uClipFromCamera", mClipFromCamera);
  for (const VirtualDraw& d : draws) {
    p.set("uObjectToCamera", d.objectToCamera);
    mMeshes->get(d.mesh).draw();
  }
  glColorMaski(0, GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glBlendEquation(GL_FUNC_ADD);
  glDisablei(GL_BLEND, 0);
}

/// gtao.frag at the AO resolution: both occlusion terms per AO pixel.
void AmbientOcclusion::horizonSearch(const GBuffer& gbuffer, GLuint realNormalOriginal) {
  glBindFramebuffer(GL_FRAMEBUFFER, mLowFbo.id());
  glViewport(0, 0, mLowWidth, mLowHeight);
  const gl::Program& p = mGtaoProgram;
  p.use();
  gbuffer.bindRealSurfaces(p);
  const GBufferTextures g = gbuffer.textures();
  bindTextures(p, {{"uGb1", {kUnitGb1, g.gb1}},
                   {"uGb2", {kUnitGb2, g.gb2}},
                   {"uGbDepth", {kUnitGbDepth, g.depth}},
                   {"uRealNormalOriginal", {kUnitNormalOriginal, realNormalOriginal}},
                   {"uSamples", {kUnitSamples, mSamples.id()}}});
  p.set("uRadius", mOptions.radius);
  p.set("uDirections", mOptions.directions);
  p.set("uSteps", mOptions.steps);
  p.set("uIntensity", mOptions.intensity);
  p.set("uScale", mScale);
  p.set("uMinThickness", kMinVirtualThickness);
  glBindVertexArray(mEmptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

/// ao_upsample.frag: full-resolution terms into texture() and GB3.a (colour mask on RGB).
void AmbientOcclusion::upsample(const GBuffer& gbuffer) {
  const GBufferTextures g = gbuffer.textures();
  if (mUpsampleGb3 != g.gb3) {
    mUpsampleFbo = gl::makeFramebuffer({mAo.id(), g.gb3}, 0);
    mUpsampleGb3 = g.gb3;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, mUpsampleFbo.id());
  glViewport(0, 0, mWidth, mHeight);
  const gl::Program& p = mUpsampleProgram;
  p.use();
  gbuffer.bindRealSurfaces(p);  // the intrinsics of common.glsl
  bindTextures(p, {{"uAo", {kUnitLowAo, mLowAo.id()}},
                   {"uGb1", {kUnitGb1, g.gb1}},
                   {"uGb2", {kUnitGb2, g.gb2}},
                   {"uGbDepth", {kUnitGbDepth, g.depth}}});
  p.set("uScale", mScale);
  glColorMaski(1, GL_FALSE, GL_FALSE, GL_FALSE, GL_TRUE);
  glBindVertexArray(mEmptyVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glColorMaski(1, GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
}

cv::Mat AmbientOcclusion::appliedAo(const cv::Mat& materialId) const {
  const cv::Mat terms = gl::readImage(mAo.id(), cv::Size(mWidth, mHeight), CV_32FC2);
  cv::Mat ao(mHeight, mWidth, CV_32FC1, cv::Scalar(1.0f));
  for (int y = 0; y < mHeight; ++y) {
    for (int x = 0; x < mWidth; ++x) {
      const int id = materialId.at<std::uint8_t>(y, x);
      const cv::Vec2f t = terms.at<cv::Vec2f>(y, x);
      if (id >= kFirstVirtualMaterialId) {
        ao.at<float>(y, x) = t[0];
      } else if (id > 0 && t[1] > 0.0f) {
        ao.at<float>(y, x) = t[0] / t[1];
      }
    }
  }
  return ao;
}

}  // namespace geomr
