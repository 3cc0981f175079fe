# Environment estimation from the camera (SPEC 9).
# Neural completion and the pull-push baseline (SPEC 9.4): inpainting.cpp, pull_push.cpp.
# OpenCV DNN stays private: no public header includes it.
geomr_module(environment
  SOURCES
    src/pull_push.cpp
    src/inpainting.cpp
  PUBLIC_DEPENDS
    geomr::reconstruction opencv_core
  PRIVATE_DEPENDS
    opencv_dnn opencv_imgproc opencv_imgcodecs)
