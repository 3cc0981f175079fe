# TSDF fusion on OpenVDB: projective integration, ray casting, marching cubes; camera tracking on
# the TSDF with OpenCV's RGB-D odometries as baselines. OpenVDB, TBB and OpenCV rgbd stay private:
# no public header includes them.
geomr_module(fusion
  SOURCES
    src/tsdf_integration.cpp
    src/tsdf_volume.cpp
    src/tsdf_raycast.cpp
    src/camera_tracker.cpp
  PUBLIC_DEPENDS
    geomr::mesh geomr::core
  PRIVATE_DEPENDS
    OpenVDB::openvdb TBB::tbb opencv_imgproc opencv_rgbd)
