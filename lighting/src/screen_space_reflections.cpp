#include "screen_space_reflections.hpp"

#include <algorithm>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

/// Texture units of ssr_trace.frag besides real_surface.glsl's (bound by bindRealSurfaces).
constexpr GLuint kUnitColor = kFirstFreeTextureUnit, kUnitHiZ = 5, kUnitGb1 = 6, kUnitGb2 = 7,
                 kUnitWeight = 8, kUnitFallback = 9, kUnitGbDepth = 10;
/// Levels of the hierarchical depth buffer: cells of up to 2^(levels - 1) pixels.
constexpr int kMaxHiZLevels = 6;
/// Levels of the colour copy: roughness picks a blur of up to 2^4 pixels.
constexpr int kColorLevels = 5;

gl::Framebuffer levelFramebuffer(GLuint texture, int level) {
  GLuint fbo = 0;
  glCreateFramebuffers(1, &fbo);
  glNamedFramebufferTexture(fbo, GL_COLOR_ATTACHMENT0, texture, level);
  glNamedFramebufferDrawBuffer(fbo, GL_COLOR_ATTACHMENT0);
  return gl::Framebuffer(fbo);
}

}  // namespace

void ReflectionOptions::validate() const {
  if (maxSteps < 8 || maxSteps > 1024 || !(thickness > 0.0f) || !(maxDistance > 0.0f) ||
      !(maxRoughness > 0.0f && maxRoughness <= 1.0f)) {
    throw PreconditionError(
        "ReflectionOptions: maxSteps 8..1024, thickness and maxDistance > 0, maxRoughness in "
        "(0, 1]");
  }
}

ScreenSpaceReflections::ScreenSpaceReflections(int width, int height,
                                               const ReflectionOptions& options)
    : mWidth(width),
      mHeight(height),
      mLevels(std::min(kMaxHiZLevels, gl::fullMipLevels(width, height))),
      mOptions(options) {
  mWeight = gl::makeTexture2D(GL_RGBA16F, width, height);
  mFallback = gl::makeTexture2D(GL_RGBA16F, width, height);
  mHiZ = gl::makeTexture2D(GL_R32F, width, height, mLevels);
  glTextureParameteri(mHiZ.id(), GL_TEXTURE_MIN_FILTER, GL_NEAREST_MIPMAP_NEAREST);  // all levels
  for (int l = 0; l < mLevels; ++l) mHiZFbos.push_back(levelFramebuffer(mHiZ.id(), l));
  mColor = gl::makeTexture2D(GL_RGBA16F, width, height,
                             std::min(kColorLevels, gl::fullMipLevels(width, height)), true);
  const std::vector<gl::ShaderLookup> lookups = {gl::lightingShaderSource, gl::gbufferShaderSource,
                                                 gl::commonShaderSource};
  mHiZProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "ssr_hiz.frag"}});
  mTraceProgram = gl::Program(
      lookups, {{GL_VERTEX_SHADER, "fullscreen.vert"}, {GL_FRAGMENT_SHADER, "ssr_trace.frag"}});
  mVao = gl::makeEmptyVertexArray();
}

/// Level 0: the G-Buffer depth (empty pixels far away); level l: the minimum of the 2 x 2 (up
/// to 3 x 3 at odd sizes) texels of level l - 1 under it, so a ray in front of a cell's minimum
/// cannot meet anything in that cell.
void ScreenSpaceReflections::buildHierarchicalDepth(GLuint gbufferDepth) {
  mHiZProgram.use();
  glBindVertexArray(mVao.id());
  for (int l = 0; l < mLevels; ++l) {
    const int w = std::max(1, mWidth >> l), h = std::max(1, mHeight >> l);
    glBindFramebuffer(GL_FRAMEBUFFER, mHiZFbos[l].id());
    glViewport(0, 0, w, h);
    if (l == 0) {
      glBindTextureUnit(0, gbufferDepth);
    } else {
      // Sample only level l - 1 while level l is the target: no feedback loop.
      glTextureParameteri(mHiZ.id(), GL_TEXTURE_BASE_LEVEL, l - 1);
      glTextureParameteri(mHiZ.id(), GL_TEXTURE_MAX_LEVEL, l - 1);
      glBindTextureUnit(0, mHiZ.id());
    }
    mHiZProgram.set("uSource", 0);
    mHiZProgram.set("uLevel", l);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  }
  glTextureParameteri(mHiZ.id(), GL_TEXTURE_BASE_LEVEL, 0);
  glTextureParameteri(mHiZ.id(), GL_TEXTURE_MAX_LEVEL, mLevels - 1);
}

void ScreenSpaceReflections::apply(GLuint hdr, GLuint hdrFramebuffer, const GBufferTextures& g,
                                   const GBuffer& gbuffer) {
  buildHierarchicalDepth(g.depth);
  glCopyImageSubData(hdr, GL_TEXTURE_2D, 0, 0, 0, 0, mColor.id(), GL_TEXTURE_2D, 0, 0, 0, 0, mWidth,
                     mHeight, 1);
  glGenerateTextureMipmap(mColor.id());

  glBindFramebuffer(GL_FRAMEBUFFER, hdrFramebuffer);
  glViewport(0, 0, mWidth, mHeight);
  glEnable(GL_BLEND);
  glBlendFunc(GL_ONE, GL_ONE);  // float target: the (signed) change is added
  const gl::Program& p = mTraceProgram;
  p.use();
  gbuffer.bindRealSurfaces(p);
  const std::pair<const char*, std::pair<GLuint, GLuint>> samplers[] = {
      {"uColor", {kUnitColor, mColor.id()}},
      {"uHiZ", {kUnitHiZ, mHiZ.id()}},
      {"uGb1", {kUnitGb1, g.gb1}},
      {"uGb2", {kUnitGb2, g.gb2}},
      {"uGbDepth", {kUnitGbDepth, g.depth}},
      {"uReflectionWeight", {kUnitWeight, mWeight.id()}},
      {"uReflectionFallback", {kUnitFallback, mFallback.id()}}};
  for (const auto& [name, unit] : samplers) {
    glBindTextureUnit(unit.first, unit.second);
    p.set(name, static_cast<int>(unit.first));
  }
  p.set("uHiZLevels", mLevels);
  p.set("uColorLods",
        static_cast<float>(std::min(kColorLevels, gl::fullMipLevels(mWidth, mHeight)) - 1));
  p.set("uMaxSteps", mOptions.maxSteps);
  p.set("uThickness", mOptions.thickness);
  p.set("uMaxDistance", mOptions.maxDistance);
  p.set("uMaxRoughness", mOptions.maxRoughness);
  glBindVertexArray(mVao.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glDisable(GL_BLEND);
}

}  // namespace geomr
