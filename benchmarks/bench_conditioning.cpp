// The whole depth conditioner and its hole-filling stage per 640 x 480 frame, one thread and the
// default thread count (cv::setNumThreads), on real frames: registered 7-Scenes and the
// unregistered, distorted NYU frame.
//   build/benchmarks/bench_conditioning

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/conditioning/hole_filling.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

geomr::RgbdFrame load(const std::string& path) { return geomr::openSource(kData + path)->read(0); }

/// Arg 0: thread count for OpenCV (0 = default).
void setThreads(const benchmark::State& state) {
  cv::setNumThreads(state.range(0) == 0 ? -1 : static_cast<int>(state.range(0)));
}

void BM_Conditioner(benchmark::State& state, const char* path) {
  setThreads(state);
  const geomr::RgbdFrame frame = load(path);
  geomr::DepthConditioner conditioner;
  geomr::ConditioningTimings sum;
  for (auto _ : state) {
    const geomr::ConditionedFrame c = conditioner.process(frame);
    sum += c.timings;
    benchmark::DoNotOptimize(c.depth.data);
  }
  const geomr::ConditioningTimings mean = sum / static_cast<double>(state.iterations());
  state.counters["map_ms"] = mean.mapMs;
  state.counters["crop_ms"] = mean.cropMs;
  state.counters["fill_ms"] = mean.fillMs;
  state.counters["filter_ms"] = mean.filterMs;
}
BENCHMARK_CAPTURE(BM_Conditioner, 7scenes, "/rgbd/7scenes-redkitchen")
    ->Arg(1)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Conditioner, nyu, "/rgbd/single/nyu")
    ->Arg(1)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond);

void BM_HoleFilling(benchmark::State& state) {
  setThreads(state);
  const geomr::RgbdFrame frame = load("/rgbd/7scenes-redkitchen");
  cv::Mat label(frame.depth.size(), CV_8UC1, cv::Scalar(geomr::kDepthHole));
  label.setTo(geomr::kDepthMeasured, frame.depth > 0.0f);
  int filled = 0;
  for (auto _ : state) {
    cv::Mat depth = frame.depth.clone(), l = label.clone();
    filled = geomr::fillDepthHoles(depth, l, frame.color);
  }
  state.counters["filled_px"] = filled;
}
BENCHMARK(BM_HoleFilling)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
