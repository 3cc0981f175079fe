add_executable(geomr
  geomr/main.cpp
  geomr/cli_common.cpp
  geomr/report_meta.cpp
  geomr/progress.cpp
  geomr/cmd_info.cpp
  geomr/cmd_condition.cpp
  geomr/cmd_demo.cpp
  geomr/cmd_synth.cpp
  geomr/cmd_normals_eval.cpp
  geomr/cmd_ibl.cpp
  geomr/cmd_env.cpp
  geomr/config_reader.cpp
  geomr/scene_file.cpp
  geomr/cmd_render.cpp
  geomr/video_output.cpp
  geomr/cmd_fuse.cpp
  geomr/cmd_track.cpp
  geomr/cmd_inpaint.cpp
  geomr/cmd_calibrate.cpp
  geomr/cmd_live.cpp
  geomr/live_loop.cpp
  geomr/visualize.cpp)
target_link_libraries(geomr PRIVATE geomr::pipeline geomr::environment geomr::lighting geomr::normals
                                    geomr::fusion geomr::conditioning geomr::sources CLI11::CLI11
                                    nlohmann_json::nlohmann_json yaml-cpp opencv_imgproc
                                    opencv_imgcodecs opencv_videoio TBB::tbb)
target_compile_definitions(geomr PRIVATE GEOMR_DATA_DIR="${GEOMR_DATA_DIR}"
                                         GEOMR_VERSION="${PROJECT_VERSION}")
target_include_directories(geomr PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/common)
geomr_warnings(geomr)
