# Depth conditioning: depth-to-colour mapping, edge alignment and edge self-calibration, crop,
# hole filling, guided filter and the DepthConditioner that runs them in order. Ceres stays
# private: no public header includes it.
geomr_module(conditioning
  SOURCES
    src/depth_mapping.cpp
    src/edge_alignment.cpp
    src/edge_calibration.cpp
    src/edge_refinement.cpp
    src/hole_filling.cpp
    src/guided_filter.cpp
    src/depth_conditioner.cpp
  PUBLIC_DEPENDS
    geomr::core
  PRIVATE_DEPENDS
    opencv_imgproc
    opencv_calib3d
    Ceres::ceres)
