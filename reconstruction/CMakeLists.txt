geomr_module(reconstruction
  SOURCES
    src/camera.cpp
    src/rigid_transform.cpp
    src/image_io.cpp
    src/frame_source.cpp
    src/file_list_source.cpp
    src/seven_scenes_source.cpp
    src/tum_source.cpp
    src/redwood_source.cpp
    src/single_frame_source.cpp
    src/openni2_source.cpp
    src/visualize.cpp
    src/depth_mapping.cpp
    src/edge_alignment.cpp
    src/hole_filling.cpp
    src/guided_filter.cpp
    src/depth_conditioner.cpp
    src/synthetic_scene.cpp
    src/mesh.cpp
    src/tsdf_volume.cpp
  PUBLIC_DEPENDS
    opencv_core Eigen3::Eigen
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json PkgConfig::OPENNI2
    OpenVDB::openvdb TBB::tbb)
