include(GoogleTest)

add_library(geomr_test_support STATIC support/test_support.cpp)
target_include_directories(geomr_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(geomr_test_support PUBLIC geomr::core GTest::gtest GTest::gmock)
target_compile_definitions(geomr_test_support PRIVATE
  GEOMR_DATA_DIR="${GEOMR_DATA_DIR}" GEOMR_CLI="$<TARGET_FILE:geomr>")
geomr_warnings(geomr_test_support)

# geomr_test(NAME SOURCES...): one GoogleTest executable, its tests registered with CTest.
function(geomr_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE geomr_test_support GTest::gtest_main)
  geomr_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endfunction()

geomr_test(test_core core/test_camera.cpp core/test_rigid_transform.cpp core/test_trajectory.cpp
           core/test_atomic_file.cpp)
# OpenCV's projectPoints is the reference of the distortion model.
target_link_libraries(test_core PRIVATE opencv_calib3d)

geomr_test(test_sources sources/test_sources.cpp sources/test_bad_input.cpp
           sources/test_openni2_source.cpp sources/test_oni_validation.cpp
           sources/test_trajectory_override.cpp)
target_link_libraries(test_sources PRIVATE geomr::sources opencv_imgcodecs opencv_imgproc)

geomr_test(test_conditioning
  conditioning/test_depth_mapping.cpp
  conditioning/test_hole_filling.cpp
  conditioning/test_guided_filter.cpp
  conditioning/test_depth_conditioner.cpp
  conditioning/test_edge_calibration.cpp)
# ximgproc is the reference the guided filter is checked against.
target_link_libraries(test_conditioning PRIVATE geomr::conditioning geomr::sources
                                                opencv_imgcodecs opencv_imgproc opencv_calib3d
                                                opencv_ximgproc)

geomr_test(test_normals normals/test_normal_estimation.cpp normals/test_planes.cpp
           normals/test_normal_evaluation.cpp)
target_link_libraries(test_normals PRIVATE geomr::normals geomr::conditioning geomr::sources)

geomr_test(test_cli apps/test_cli.cpp apps/test_bundled_sources_cli.cpp apps/test_exit_codes.cpp
           apps/test_calibrate_cli.cpp)
target_link_libraries(test_cli PRIVATE nlohmann_json::nlohmann_json opencv_imgcodecs)
add_dependencies(test_cli geomr)

geomr_test(test_ibl lighting/test_ibl.cpp lighting/test_gl_ibl.cpp)
target_link_libraries(test_ibl PRIVATE geomr::lighting)

geomr_test(test_environment environment/test_environment_estimation.cpp
           environment/test_inpainting.cpp environment/test_gl_environment.cpp
           environment/test_environment_bad_input.cpp)
target_link_libraries(test_environment PRIVATE geomr::environment opencv_imgcodecs opencv_imgproc
                                               nlohmann_json::nlohmann_json)
target_compile_definitions(test_environment PRIVATE
  GEOMR_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
add_dependencies(test_environment geomr)

geomr_test(test_gbuffer gbuffer/test_gbuffer.cpp)
target_link_libraries(test_gbuffer PRIVATE geomr::gbuffer)

geomr_test(test_lighting lighting/test_lighting.cpp lighting/test_light_estimation.cpp
           lighting/test_camera_response.cpp)
target_link_libraries(test_lighting PRIVATE geomr::lighting opencv_imgcodecs)
target_compile_definitions(test_lighting PRIVATE
  GEOMR_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data/golden")

# The renderer's effects, one executable each (issue 17): analytic and Monte Carlo references.
geomr_test(test_ssao lighting/test_ssao.cpp)
target_link_libraries(test_ssao PRIVATE geomr::lighting opencv_imgproc)
geomr_test(test_point_shadows lighting/test_point_shadows.cpp)
target_link_libraries(test_point_shadows PRIVATE geomr::lighting)
geomr_test(test_ltc lighting/test_ltc.cpp)
target_link_libraries(test_ltc PRIVATE geomr::lighting)
geomr_test(test_reflections lighting/test_reflections.cpp)
target_link_libraries(test_reflections PRIVATE geomr::lighting opencv_imgproc)

geomr_test(test_render_outputs apps/test_render_outputs_cli.cpp)
target_link_libraries(test_render_outputs PRIVATE nlohmann_json::nlohmann_json opencv_imgcodecs)
add_dependencies(test_render_outputs geomr)
geomr_test(test_demo_edges apps/test_demo_edges_cli.cpp)
target_link_libraries(test_demo_edges PRIVATE geomr::lighting nlohmann_json::nlohmann_json opencv_imgcodecs
                                              opencv_imgproc)
add_dependencies(test_demo_edges geomr)

geomr_test(test_render_cli apps/test_render_cli.cpp apps/test_live_cli.cpp)
target_link_libraries(test_render_cli PRIVATE nlohmann_json::nlohmann_json opencv_imgcodecs)
add_dependencies(test_render_cli geomr)

geomr_test(test_mesh mesh/test_mesh.cpp mesh/test_mesh_malformed.cpp)
target_link_libraries(test_mesh PRIVATE geomr::mesh)

geomr_test(test_fusion fusion/test_tsdf.cpp fusion/test_tsdf_bad_input.cpp apps/test_fuse_cli.cpp
           fusion/test_camera_tracker.cpp apps/test_track_cli.cpp fusion/test_tsdf_raycast.cpp)
# OpenVDB reads the .vdb files back: the reference of their format.
target_link_libraries(test_fusion PRIVATE geomr::fusion geomr::sources nlohmann_json::nlohmann_json
                                          OpenVDB::openvdb)
add_dependencies(test_fusion geomr)

geomr_test(test_pipeline pipeline/test_pipeline.cpp)
target_link_libraries(test_pipeline PRIVATE geomr::pipeline geomr::sources)

# The architecture of the README: dependencies point down the module layers and are all used; no
# public header exposes PCL, OpenVDB, Ceres, yaml-cpp, OpenCV DNN, TBB or OpenNI2.
add_test(NAME ModuleGraph.DependenciesPointDownAndAreUsed
         COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR}
                 -P ${PROJECT_SOURCE_DIR}/cmake/check_module_graph.cmake)
