# geomr_benchmark(NAME LIBS...): one Google Benchmark program over the bundled data (main() in
# bench_main.cpp tunes the allocator as the geomr binary does).
function(geomr_benchmark name)
  add_executable(${name} ${name}.cpp bench_main.cpp)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/apps/common)
  target_link_libraries(${name} PRIVATE benchmark::benchmark ${ARGN})
  target_compile_definitions(${name} PRIVATE GEOMR_DATA_DIR="${GEOMR_DATA_DIR}")
  geomr_warnings(${name})
endfunction()

geomr_benchmark(bench_sources geomr::sources opencv_imgcodecs)
geomr_benchmark(bench_depth_mapping geomr::conditioning geomr::sources opencv_imgcodecs)
geomr_benchmark(bench_guided_filter geomr::conditioning opencv_imgcodecs opencv_imgproc opencv_ximgproc)
geomr_benchmark(bench_conditioning geomr::conditioning geomr::sources opencv_imgcodecs opencv_imgproc)
geomr_benchmark(bench_normals geomr::normals geomr::conditioning geomr::sources opencv_imgcodecs)
geomr_benchmark(bench_environment geomr::environment geomr::sources)
geomr_benchmark(bench_render geomr::lighting geomr::normals geomr::conditioning geomr::sources)
geomr_benchmark(bench_fusion geomr::fusion geomr::sources opencv_imgcodecs TBB::tbb)
geomr_benchmark(bench_inpainting geomr::environment opencv_imgproc)

# The soak of docs/reliability.md: memory, file descriptors and GL objects over long runs (a
# program of its own, not Google Benchmark: one run takes minutes).
add_executable(geomr_soak soak.cpp)
target_link_libraries(geomr_soak PRIVATE geomr::pipeline geomr::fusion geomr::sources geomr::gl
                                         nlohmann_json::nlohmann_json)
geomr_warnings(geomr_soak)
