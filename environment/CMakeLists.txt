# Environment estimation from the camera (docs/design.md section 9): single image, LUT and stitching (CPU
# reference path; the GL path of 9.2 and 9.3 in gl_environment.hpp, shaders embedded), neural
# completion and the pull-push baseline (9.4). OpenCV DNN and GL stay private: no public header
# includes them.
geomr_module(environment
  SOURCES
    src/single_image.cpp
    src/lookup_texture.cpp
    src/stitching.cpp
    src/environment_estimator.cpp
    src/evaluation.cpp
    src/pull_push.cpp
    src/inpainting.cpp
    src/gl_environment.cpp
  PUBLIC_DEPENDS
    geomr::lighting geomr::gl opencv_core
  PRIVATE_DEPENDS
    opencv_dnn opencv_imgproc opencv_imgcodecs)
geomr_embed_shaders(geomr_environment FUNCTION environmentShaderSource FILES
  shaders/lut_apply.frag
  shaders/stitch.vert
  shaders/stitch.geom
  shaders/stitch.frag)
