# Per-pixel normals of conditioned depth (estimateNormals), PCL / OpenCV reference estimators,
# plane detection (PCL segmentation + Ceres refinement), tracking and plane-blended normals.
# PCL, Ceres and OpenCV rgbd stay private: no public header includes them.
geomr_module(normals
  SOURCES
    src/normal_estimation.cpp
    src/normal_baselines.cpp
    src/plane_detection.cpp
    src/plane_tracker.cpp
    src/normal_blending.cpp
    src/normal_evaluation.cpp
    src/plane_blended_normals.cpp
  PUBLIC_DEPENDS
    geomr::conditioning geomr::mesh geomr::core
  PRIVATE_DEPENDS
    ${PCL_LIBRARIES} Ceres::ceres opencv_rgbd opencv_imgproc)
target_include_directories(geomr_normals SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(geomr_normals PRIVATE ${PCL_DEFINITIONS})
