#pragma once
// Screen-space reflections of the lit frame (docs/design.md section 7, "Reflections"): for every
// pixel whose image-based specular term has a weight (virtual surfaces and real surfaces with an
// overridden material), a ray along the mirror direction is marched through a hierarchical
// minimum-depth buffer of the G-Buffer (both worlds), and where it hits, the lit HDR colour there
// (blurred mips for rough surfaces) replaces the environment probe's specular radiance, faded by a
// confidence. Private to lighting/.

#include "geomr/gbuffer/gbuffer_textures.hpp"
#include "geomr/gl/gl.hpp"
#include "geomr/lighting/renderer.hpp"

namespace geomr {

/// The pass and its textures. The lighting pass writes the weights into weightTexture() and
/// fallbackTexture() (its colour attachments 2 and 3); apply() then adds, into the HDR target,
///   confidence x (weight x L_hit - weight x L_probe),
/// with weight = the IBL specular factor (f0 A + B) x AO and L_probe the probe's specular
/// radiance the lighting pass used. Where no ray hits, the probe's reflection stays.
class ScreenSpaceReflections {
 public:
  /// `width` x `height`: the output image. Throws geomr::Error when shaders fail to build.
  ScreenSpaceReflections(int width, int height, const ReflectionOptions& options);

  /// RGBA16F, rgb: weight of the reflected radiance (lighting.frag's output 2).
  GLuint weightTexture() const { return mWeight.id(); }
  /// RGBA16F, rgb: weight x the probe's specular radiance (lighting.frag's output 3).
  GLuint fallbackTexture() const { return mFallback.id(); }

  /// Adds the reflections into `hdr` (RGBA16F, the lighting pass's target, level 0) through
  /// `hdrFramebuffer` (hdr as its only draw buffer), tracing against the G-Buffer `g` of
  /// `gbuffer` (which sets the camera uniforms).
  void apply(GLuint hdr, GLuint hdrFramebuffer, const GBufferTextures& g, const GBuffer& gbuffer);

 private:
  void buildHierarchicalDepth(GLuint gbufferDepth);

  int mWidth, mHeight, mLevels;
  ReflectionOptions mOptions;
  gl::Texture mWeight, mFallback;
  gl::Texture mHiZ;                       ///< R32F min depth, metres; empty = 1e30
  std::vector<gl::Framebuffer> mHiZFbos;  ///< one per level
  gl::Texture mColor;                     ///< RGBA16F copy of the lit frame with mips
  gl::Program mHiZProgram, mTraceProgram;
  gl::VertexArray mVao;
};

}  // namespace geomr
