# The mixed-reality frame pipeline (docs/design.md section 7, frame order): camera tracking and
# TSDF fusion where poses are estimated, depth conditioning, plane-blended normals, the estimated
# environment and its light probe, the main light, and the differential renderer, one RGB-D frame
# at a time into a GL context the caller owns. GL stays private: no public header includes it.
geomr_module(pipeline
  SOURCES
    src/mixed_reality_pipeline.cpp
  PUBLIC_DEPENDS
    geomr::environment geomr::lighting geomr::normals geomr::fusion geomr::conditioning
    opencv_core
  PRIVATE_DEPENDS
    opencv_imgproc)
