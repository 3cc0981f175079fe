#pragma once
// The G-Buffer as the passes that read it (lighting/) see it on the GPU: read-only texture names,
// the texture units of the real-surface samplers and the shader files a reading pass includes.
// Nothing here changes a GBuffer. GL-level: includes gl.hpp; image-level code uses gbuffer.hpp.

#include <string_view>

#include "geomr/gbuffer/gbuffer.hpp"
#include "geomr/gl/gl.hpp"

namespace geomr {

namespace gl {
/// The shader files of gbuffer/shaders/ (generated at build time). A pass reading the G-Buffer
/// includes common.glsl (normal decoding, back-projection, window depth) and real_surface.glsl
/// (the real surfaces of the frame, bound by GBuffer::bindRealSurfaces).
std::string_view gbufferShaderSource(std::string_view file);
}  // namespace gl

/// Texture units GBuffer::bindRealSurfaces binds the real_surface.glsl samplers to; a pass that
/// calls it binds its own textures from kFirstFreeTextureUnit on.
constexpr GLuint kUnitRealDepth = 0, kUnitRealNormal = 1, kUnitCameraColor = 2, kUnitRegions = 3;
constexpr GLuint kFirstFreeTextureUnit = 4;

/// GL names of a GBuffer's targets (GBuffer::textures()), layout of gbuffer.hpp, to sample
/// from. Valid while the GBuffer lives; the contents are those of its last fill().
struct GBufferTextures {
  GLuint gb1 = 0;       ///< RGBA8 octahedral normal, roughness
  GLuint gb2 = 0;       ///< RGBA8 diffuse albedo, material id
  GLuint gb3 = 0;       ///< RGBA8 f0, ambient occlusion
  GLuint depth = 0;     ///< R32F camera z, metres (0 = empty)
  GLuint coverage = 0;  ///< R8 virtual coverage in [0, 1]
};

}  // namespace geomr
