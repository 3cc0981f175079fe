add_executable(geomr
  geomr/main.cpp
  geomr/cli_common.cpp
  geomr/progress.cpp
  geomr/cmd_info.cpp
  geomr/cmd_demo.cpp)
target_link_libraries(geomr PRIVATE geomr::reconstruction CLI11::CLI11 nlohmann_json::nlohmann_json
                                    opencv_imgproc)
target_compile_definitions(geomr PRIVATE GEOMR_DATA_DIR="${GEOMR_DATA_DIR}"
                                         GEOMR_VERSION="${PROJECT_VERSION}")
geomr_warnings(geomr)
