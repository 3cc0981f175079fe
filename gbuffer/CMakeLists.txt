# The differential G-Buffer (SPEC section 6): headless EGL context, GL helpers, meshes, the
# real + virtual fill passes and manipulations. GL handles stay in gl.hpp / gbuffer_gl.hpp.
geomr_module(gbuffer
  SOURCES
    src/gl_context.cpp
    src/gl.cpp
    src/gl_camera.cpp
    src/material.cpp
    src/mesh.cpp
    src/mesh_io.cpp
    src/manipulation.cpp
    src/gbuffer.cpp
  PUBLIC_DEPENDS
    geomr::normals geomr::reconstruction OpenGL::OpenGL OpenGL::EGL
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader)
geomr_embed_shaders(geomr_gbuffer FUNCTION gbufferShaderSource FILES
  shaders/common.glsl
  shaders/real_surface.glsl
  shaders/fullscreen.vert
  shaders/cube_layers.geom
  shaders/cube_face.glsl
  shaders/gbuffer_real.frag
  shaders/gbuffer_virtual.vert
  shaders/gbuffer_virtual.frag)
