add_executable(geomr
  geomr/main.cpp
  geomr/cli_common.cpp
  geomr/progress.cpp
  geomr/cmd_info.cpp
  geomr/cmd_condition.cpp
  geomr/cmd_demo.cpp
  geomr/cmd_inpaint.cpp)
target_link_libraries(geomr PRIVATE geomr::reconstruction CLI11::CLI11 nlohmann_json::nlohmann_json
                                    opencv_imgproc)
target_compile_definitions(geomr PRIVATE GEOMR_DATA_DIR="${GEOMR_DATA_DIR}"
                                         GEOMR_VERSION="${PROJECT_VERSION}")
target_include_directories(geomr PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/common)
geomr_warnings(geomr)
target_link_libraries(geomr PRIVATE geomr::environment opencv_imgcodecs)
