# The differential G-Buffer (docs/design.md section 6): materials, the real + virtual fill passes and
# manipulations, on the GL plumbing of gl/. Passes that read the G-Buffer on the GPU (lighting) see
# it through gbuffer_textures.hpp only: texture names, sampler units and the shader files they
# include; its GL state stays in src/.
geomr_module(gbuffer
  SOURCES
    src/gl_camera.cpp
    src/material.cpp
    src/manipulation.cpp
    src/gbuffer.cpp
  PUBLIC_DEPENDS
    geomr::gl geomr::mesh geomr::core
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs)
geomr_embed_shaders(geomr_gbuffer FUNCTION gbufferShaderSource FILES
  shaders/common.glsl
  shaders/real_surface.glsl
  shaders/gbuffer_real.frag
  shaders/gbuffer_virtual.vert
  shaders/gbuffer_virtual.frag)
