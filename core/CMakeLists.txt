# Shared vocabulary of every module: the error policy, cameras and distortion, rigid transforms,
# RGB-D frames, trajectories, image I/O (colour JPEGs through TurboJPEG, which reports libjpeg's
# warnings), atomic outputs, colour arithmetic and timing.
geomr_module(core
  SOURCES
    src/camera.cpp
    src/rigid_transform.cpp
    src/image_io.cpp
    src/atomic_file.cpp
    src/image_contract.cpp
    src/colour.cpp
    src/trajectory.cpp
  PUBLIC_DEPENDS
    opencv_core Eigen3::Eigen
  PRIVATE_DEPENDS
    opencv_imgproc opencv_imgcodecs PkgConfig::TURBOJPEG)
