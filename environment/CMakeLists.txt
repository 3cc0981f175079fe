# Environment estimation from the camera (SPEC section 9): single image, LUT and stitching (CPU
# reference path), neural completion and the pull-push baseline (9.4). OpenCV DNN stays private:
# no public header includes it.
geomr_module(environment
  SOURCES
    src/tone_mapping.cpp
    src/single_image.cpp
    src/lookup_texture.cpp
    src/stitching.cpp
    src/environment_estimator.cpp
    src/evaluation.cpp
    src/pull_push.cpp
    src/inpainting.cpp
  PUBLIC_DEPENDS
    geomr::lighting opencv_core
  PRIVATE_DEPENDS
    opencv_dnn opencv_imgproc opencv_imgcodecs)
