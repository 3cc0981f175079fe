add_executable(bench_sources bench_sources.cpp)
target_link_libraries(bench_sources PRIVATE geomr::reconstruction benchmark::benchmark
                                            opencv_imgcodecs)
target_compile_definitions(bench_sources PRIVATE GEOMR_DATA_DIR="${GEOMR_DATA_DIR}")
geomr_warnings(bench_sources)
