# Frame sources: every dataset reader, OpenNI2 recordings and sensors, and the synthetic scene
# behind one FrameSource interface. OpenNI2 stays private: no public header includes it.
geomr_module(sources
  SOURCES
    src/frame_source.cpp
    src/file_list_source.cpp
    src/seven_scenes_source.cpp
    src/tum_source.cpp
    src/redwood_source.cpp
    src/single_frame_source.cpp
    src/openni2_source.cpp
    src/oni_container.cpp
    src/synthetic_scene.cpp
    src/synthetic_source.cpp
  PUBLIC_DEPENDS
    geomr::core
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json PkgConfig::OPENNI2)
