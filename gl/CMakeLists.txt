# GL plumbing of the GL modules (gbuffer, lighting, environment), no rendering method of its own:
# the headless EGL context (gl_context.hpp), RAII GL objects, programs built from embedded shader
# files and timer queries (gl.hpp), cv::Mat <-> texture transfers (texture_io.hpp), meshes on the
# GPU (mesh_cache.hpp), layered cube-map rendering (cube_faces.hpp with shaders/cube_layers.geom
# and cube_face.glsl), the timing of GL operations (gl_timing.hpp, no GL types: public headers of
# lighting and environment include it) and the full-screen triangle (shaders/fullscreen.vert).
geomr_module(gl
  SOURCES
    src/gl_context.cpp
    src/gl.cpp
    src/gl_timing.cpp
    src/texture_io.cpp
    src/mesh_cache.cpp
    src/cube_faces.cpp
  PUBLIC_DEPENDS
    geomr::mesh geomr::core opencv_core OpenGL::OpenGL OpenGL::EGL)
geomr_embed_shaders(geomr_gl FUNCTION commonShaderSource FILES
  shaders/fullscreen.vert
  shaders/cube_layers.geom
  shaders/cube_face.glsl)
