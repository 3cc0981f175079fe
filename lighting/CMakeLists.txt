# Image-based lighting (SPEC section 8), CPU reference path: cube maps, DFG, prefiltering.
geomr_module(lighting
  SOURCES
    src/cubemap.cpp
    src/ibl.cpp
  PUBLIC_DEPENDS
    geomr::reconstruction opencv_core
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs)
