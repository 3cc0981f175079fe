// Frame decoding speed of each source against plain OpenCV decoding of the same files, so the
// cost of the source layer (listing, checks, conversion to metres and RGB) is visible as a ratio.
//   build/benchmarks/bench_sources

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/imgcodecs.hpp>

#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

void BM_SevenScenesSource(benchmark::State& state) {
  auto source = geomr::openSource(kData + "/rgbd/7scenes-redkitchen");
  const std::size_t n = *source->info().frameCount;
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(source->read(i++ % n));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SevenScenesSource)->Unit(benchmark::kMillisecond);

void BM_OpenCVImreadSameFiles(benchmark::State& state) {
  char name[64];
  std::size_t i = 0;
  for (auto _ : state) {
    std::snprintf(name, sizeof name, "/rgbd/7scenes-redkitchen/frame-%06zu", i++ % 16);
    benchmark::DoNotOptimize(cv::imread(kData + name + ".color.jpg", cv::IMREAD_COLOR));
    benchmark::DoNotOptimize(cv::imread(kData + name + ".depth.png", cv::IMREAD_UNCHANGED));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_OpenCVImreadSameFiles)->Unit(benchmark::kMillisecond);

void BM_OniRecording(benchmark::State& state) {
  for (auto _ : state) {
    auto source = geomr::openSource(kData + "/rgbd/oni/kinect-v1-12frames.oni");
    std::size_t frames = 0;
    while (source->next()) ++frames;
    benchmark::DoNotOptimize(frames);
  }
  state.SetItemsProcessed(state.iterations() * 12);
}
BENCHMARK(BM_OniRecording)->Unit(benchmark::kMillisecond);

void BM_NyuFrame(benchmark::State& state) {
  auto source = geomr::openSource(kData + "/rgbd/single/nyu");
  for (auto _ : state) benchmark::DoNotOptimize(source->read(0));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_NyuFrame)->Unit(benchmark::kMillisecond);

}  // namespace
