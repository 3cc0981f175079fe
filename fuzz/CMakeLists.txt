# libFuzzer harnesses, one per reader of user data (docs/reliability.md, "Fuzzing"). Opt-in and
# never part of the normal or CI build: scripts/fuzz.sh configures its own build folder with
# Clang, -DGEOMR_FUZZ=ON and the whole tree compiled with
# -fsanitize=fuzzer-no-link,address,undefined, so that every GeoMR library is instrumented; the
# harnesses link with -fsanitize=fuzzer,address,undefined.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GEOMR_FUZZ needs Clang with libFuzzer (Debian 'clang' and "
                      "'libfuzzer-14-dev'; configure with CC=clang CXX=clang++, see scripts/fuzz.sh)")
endif()

set(GEOMR_FUZZ_SANITIZERS -fsanitize=fuzzer,address,undefined)

# geomr_fuzzer(NAME SOURCES ... LIBS ...): one harness executable fuzz_NAME from fuzz_NAME.cpp.
function(geomr_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cpp ${ARG_SOURCES})
  target_compile_options(fuzz_${name} PRIVATE ${GEOMR_FUZZ_SANITIZERS})
  target_link_options(fuzz_${name} PRIVATE ${GEOMR_FUZZ_SANITIZERS})
  target_link_libraries(fuzz_${name} PRIVATE geomr::sources opencv_imgcodecs ${ARG_LIBS})
  geomr_warnings(fuzz_${name})
  set_property(GLOBAL APPEND PROPERTY GEOMR_FUZZERS fuzz_${name})
endfunction()

# Folders' text files and calibration files.
geomr_fuzzer(pose_file)
geomr_fuzzer(intrinsics_txt)
geomr_fuzzer(intrinsics_json)
geomr_fuzzer(tum_trajectory)
geomr_fuzzer(seven_scenes_folder)
geomr_fuzzer(tum_folder)
geomr_fuzzer(redwood_folder)
# Depth and colour frames through GeoMR's decoders and checks.
geomr_fuzzer(depth_png)
geomr_fuzzer(depth_pgm)
geomr_fuzzer(color_jpeg)
geomr_fuzzer(color_png)
geomr_fuzzer(float_exr)
geomr_fuzzer(float_hdr)
# `geomr inpaint` / `geomr ibl` inputs and the LUT cache.
geomr_fuzzer(panorama LIBS geomr::lighting)
geomr_fuzzer(mask)
geomr_fuzzer(lut_cache LIBS geomr::environment)
geomr_fuzzer(inpainting_model LIBS geomr::environment)
# Scene files and configs: the readers of the `geomr` application, linked in.
set(GEOMR_APP_DIR ${PROJECT_SOURCE_DIR}/apps/geomr)
geomr_fuzzer(scene_file
  SOURCES ${GEOMR_APP_DIR}/scene_file.cpp ${GEOMR_APP_DIR}/config_reader.cpp
  LIBS geomr::pipeline yaml-cpp)
geomr_fuzzer(condition_config
  SOURCES ${GEOMR_APP_DIR}/config_reader.cpp
  LIBS geomr::conditioning geomr::normals yaml-cpp)
target_include_directories(fuzz_scene_file PRIVATE ${GEOMR_APP_DIR})
target_include_directories(fuzz_condition_config PRIVATE ${GEOMR_APP_DIR})
# Meshes.
geomr_fuzzer(mesh_ply LIBS geomr::mesh)
geomr_fuzzer(mesh_obj LIBS geomr::mesh)
geomr_fuzzer(mesh_gltf LIBS geomr::mesh)
geomr_fuzzer(mesh_glb LIBS geomr::mesh)
# `.oni` recordings: the container check alone (a private header of sources/), and end to end.
geomr_fuzzer(oni_container)
target_include_directories(fuzz_oni_container PRIVATE ${PROJECT_SOURCE_DIR}/sources/src)
geomr_fuzzer(oni_source)

# The seeds made from the bundled data (scripts/fuzz.sh runs it).
add_executable(geomr_fuzz_seeds make_seeds.cpp)
target_link_options(geomr_fuzz_seeds PRIVATE -fsanitize=address,undefined)
target_link_libraries(geomr_fuzz_seeds PRIVATE geomr::environment geomr::mesh opencv_imgcodecs
                                               opencv_imgproc)
geomr_warnings(geomr_fuzz_seeds)

get_property(fuzzers GLOBAL PROPERTY GEOMR_FUZZERS)
add_custom_target(geomr_fuzzers DEPENDS ${fuzzers} geomr_fuzz_seeds)
