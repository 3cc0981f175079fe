# Environment estimation from the camera (SPEC section 9, methods 1-3), CPU reference path.
# Files of the ibl branch: tone_mapping, single_image, lookup_texture, stitching,
# environment_estimator, evaluation. (The inpainting files of method 4 are added beside these.)
geomr_module(environment
  SOURCES
    src/tone_mapping.cpp
    src/single_image.cpp
    src/lookup_texture.cpp
    src/stitching.cpp
    src/environment_estimator.cpp
    src/evaluation.cpp
  PUBLIC_DEPENDS
    geomr::lighting
  PRIVATE_DEPENDS
    opencv_imgproc)
