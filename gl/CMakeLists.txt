# GL plumbing for the GL modules: the headless EGL context, RAII GL objects, programs built from
# embedded shader files, timer queries, and the shared shaders (full-screen triangle, layered
# cube-map rendering).
geomr_module(gl
  SOURCES
    src/gl_context.cpp
    src/gl.cpp
  PUBLIC_DEPENDS
    geomr::core OpenGL::OpenGL OpenGL::EGL)
geomr_embed_shaders(geomr_gl FUNCTION commonShaderSource FILES
  shaders/fullscreen.vert
  shaders/cube_layers.geom
  shaders/cube_face.glsl)
