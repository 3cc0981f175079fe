# Lighting (docs/design.md sections 7 and 8): BRDF (GLSL + CPU reference), lights, shadow maps,
# differential shading of real surfaces, HDR, exposure, tone mapping, FXAA, main-light
# estimation; image-based lighting (cube maps, DFG, prefiltering) with a CPU reference path. GL
# plumbing comes from gl/; the G-Buffer is read through gbuffer_textures.hpp only.
geomr_module(lighting
  SOURCES
    src/cubemap.cpp
    src/ibl.cpp
    src/brdf.cpp
    src/camera_response.cpp
    src/light.cpp
    src/environment_textures.cpp
    src/ltc.cpp
    src/ltc_textures.cpp
    src/renderer.cpp
    src/screen_space_reflections.cpp
    src/point_shadows.cpp
    src/ambient_occlusion.cpp
    src/light_estimation.cpp
    src/edge_outliers.cpp
    src/gl_ibl.cpp
  PUBLIC_DEPENDS
    geomr::gbuffer geomr::gl opencv_core
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs Ceres::ceres)
geomr_embed_shaders(geomr_lighting FUNCTION lightingShaderSource FILES
  shaders/brdf.glsl
  shaders/ltc.glsl
  shaders/camera_response.glsl
  shaders/lighting.frag
  shaders/tonemap.frag
  shaders/fxaa.frag
  shaders/shadow_mesh.vert
  shaders/shadow_real.vert
  shaders/depth_only.frag
  shaders/shadow_cube.geom
  shaders/shadow_cube.frag
  shaders/point_shadow.glsl
  shaders/gtao.frag
  shaders/ao_upsample.frag
  shaders/ao_extent.frag
  shaders/ssr_hiz.frag
  shaders/ssr_trace.frag
  shaders/prefilter.frag)
