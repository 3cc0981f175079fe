# Every dependency of GeoMR, found at configure time. A missing one stops configuration with the
# Debian package that provides it (scripts/setup.sh installs them all).

macro(geomr_require found what package)
  if(NOT ${found})
    message(FATAL_ERROR "GeoMR needs ${what}: install the Debian package '${package}' "
                        "(apt-get install --no-install-recommends ${package}) or run scripts/setup.sh")
  endif()
endmacro()

find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs ximgproc rgbd dnn)
geomr_require(OpenCV_FOUND "OpenCV with contrib (ximgproc, rgbd, dnn)" "libopencv-dev libopencv-contrib-dev")

find_package(Eigen3 3.3 QUIET NO_MODULE)
geomr_require(Eigen3_FOUND "Eigen 3" "libeigen3-dev")

find_package(PCL 1.12 QUIET COMPONENTS common features segmentation)
geomr_require(PCL_FOUND "PCL (common, features, segmentation)" "libpcl-dev")

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)  # FindOpenVDB.cmake
find_package(OpenVDB QUIET)
geomr_require(OpenVDB_FOUND "OpenVDB" "libopenvdb-dev")

find_package(TBB QUIET)
geomr_require(TBB_FOUND "oneTBB" "libtbb-dev")

find_package(Ceres QUIET)
geomr_require(Ceres_FOUND "Ceres Solver" "libceres-dev")

find_package(OpenGL QUIET COMPONENTS OpenGL EGL)
geomr_require(OpenGL_EGL_FOUND "EGL and OpenGL" "libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri")

find_package(yaml-cpp QUIET)
geomr_require(yaml-cpp_FOUND "yaml-cpp (scene files)" "libyaml-cpp-dev")

find_package(TinyGLTF QUIET)
geomr_require(TinyGLTF_FOUND "tinygltf (glTF 2.0 meshes)" "libtinygltf-dev")

find_package(tinyobjloader QUIET)
geomr_require(tinyobjloader_FOUND "tinyobjloader (OBJ meshes)" "libtinyobjloader-dev")

find_package(PkgConfig QUIET)
geomr_require(PKG_CONFIG_FOUND "pkg-config" "pkg-config")
pkg_check_modules(OPENNI2 QUIET IMPORTED_TARGET libopenni2)
geomr_require(OPENNI2_FOUND "OpenNI2" "libopenni2-dev")
pkg_check_modules(TURBOJPEG QUIET IMPORTED_TARGET libturbojpeg)
geomr_require(TURBOJPEG_FOUND "TurboJPEG (JPEG decoding with libjpeg's warnings)" "libturbojpeg0-dev")

find_package(CLI11 QUIET CONFIG)
geomr_require(CLI11_FOUND "CLI11" "libcli11-dev")

find_package(nlohmann_json 3.10 QUIET)
geomr_require(nlohmann_json_FOUND "nlohmann JSON" "nlohmann-json3-dev")

if(GEOMR_BUILD_TESTS)
  find_package(GTest QUIET)
  geomr_require(GTest_FOUND "GoogleTest" "libgtest-dev")
endif()
if(GEOMR_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  geomr_require(benchmark_FOUND "Google Benchmark" "libbenchmark-dev")
endif()
