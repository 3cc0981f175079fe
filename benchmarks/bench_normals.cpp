// Normals of one conditioned 640 x 480 7-Scenes frame per method, one OpenCV thread: GeoMR's
// estimateNormals against the PCL and OpenCV references (window 7).
//   build/benchmarks/bench_normals

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include "geomr/normals/normal_baselines.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/reconstruction/depth_conditioner.hpp"
#include "geomr/reconstruction/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

const geomr::ConditionedFrame& frame() {
  static const geomr::ConditionedFrame f = geomr::DepthConditioner().process(
      geomr::openSource(kData + "/rgbd/7scenes-redkitchen")->read(0));
  return f;
}

void BM_Ours(benchmark::State& state, geomr::NormalMethod method, int radius) {
  cv::setNumThreads(1);
  const geomr::ConditionedFrame& f = frame();
  geomr::NormalEstimationOptions o;
  o.method = method;
  o.radius = radius;
  for (auto _ : state) {
    const cv::Mat n = geomr::estimateNormals(f.depth, f.intrinsics, o);
    benchmark::DoNotOptimize(n.data);
  }
  cv::setNumThreads(-1);
}

void BM_Baseline(benchmark::State& state, geomr::BaselineNormalMethod method) {
  cv::setNumThreads(1);
  const geomr::ConditionedFrame& f = frame();
  for (auto _ : state) {
    const cv::Mat n = geomr::estimateNormalsBaseline(f.depth, f.intrinsics, method, 7);
    benchmark::DoNotOptimize(n.data);
  }
  cv::setNumThreads(-1);
}

BENCHMARK_CAPTURE(BM_Ours, CentralDifference, geomr::NormalMethod::CentralDifference, 1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Ours, LeastSquaresR1, geomr::NormalMethod::LeastSquares, 1)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Ours, LeastSquaresR3, geomr::NormalMethod::LeastSquares, 3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Baseline, PclCovariance, geomr::BaselineNormalMethod::PclCovariance)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Baseline, PclAverage3DGradient,
                  geomr::BaselineNormalMethod::PclAverage3DGradient)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Baseline, OpenCvFals, geomr::BaselineNormalMethod::OpenCvFals)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Baseline, OpenCvSri, geomr::BaselineNormalMethod::OpenCvSri)
    ->Unit(benchmark::kMillisecond);

}  // namespace
