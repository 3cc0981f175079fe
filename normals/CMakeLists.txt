# Per-pixel normals of conditioned depth (estimateNormals) and PCL / OpenCV reference estimators.
# PCL and OpenCV rgbd stay private: no public header includes them.
geomr_module(normals
  SOURCES
    src/normal_estimation.cpp
    src/normal_baselines.cpp
  PUBLIC_DEPENDS
    geomr::reconstruction
  PRIVATE_DEPENDS
    ${PCL_LIBRARIES} opencv_rgbd opencv_imgproc)
target_include_directories(geomr_normals SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(geomr_normals PRIVATE ${PCL_DEFINITIONS})
