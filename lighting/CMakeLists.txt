# Lighting (SPEC section 7): BRDF (GLSL + CPU reference), lights, shadow maps, differential
# shading of real surfaces, HDR, exposure, tone mapping, FXAA, main-light estimation.
geomr_module(lighting
  SOURCES
    src/brdf.cpp
    src/tone_mapping.cpp
    src/light.cpp
    src/environment_textures.cpp
    src/renderer.cpp
    src/light_estimation.cpp
  PUBLIC_DEPENDS
    geomr::gbuffer
  PRIVATE_DEPENDS
    opencv_imgproc Ceres::ceres)
geomr_embed_shaders(geomr_lighting FUNCTION lightingShaderSource FILES
  shaders/brdf.glsl
  shaders/tonemap.glsl
  shaders/lighting.frag
  shaders/tonemap.frag
  shaders/fxaa.frag
  shaders/shadow_mesh.vert
  shaders/shadow_real.vert
  shaders/depth_only.frag)
