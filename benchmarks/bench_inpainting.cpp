// Neural panorama completion (docs/design.md section 9.4) on one OpenCV thread: the network alone
// at 256 x 128 (the thesis: 4.99 ms on an RTX 2080 Ti; target here < 20 ms on one CPU core), the
// whole Inpainter::complete at 256 x 128 and 1024 x 512, and the pull-push baseline.
//   build/benchmarks/bench_inpainting

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/environment/inpainting.hpp"
#include "geomr/environment/pull_push.hpp"

namespace {

using namespace geomr;
const std::string kModel = std::string(GEOMR_DATA_DIR) + "/models/inpainting.onnx";

/// A smooth HDR test panorama and a mask with about 40 % holes (ellipses and the ceiling).
void scene(int width, cv::Mat& pano, cv::Mat& mask) {
  const int height = width / 2;
  pano.create(height, width, CV_32FC3);
  cv::RNG rng(7);
  rng.fill(pano, cv::RNG::UNIFORM, cv::Scalar::all(0.05), cv::Scalar::all(4.0));
  cv::GaussianBlur(pano, pano, cv::Size(0, 0), width / 128.0);
  mask = cv::Mat(height, width, CV_8UC1, cv::Scalar(255));
  const double s = width / 256.0;
  cv::rectangle(mask, cv::Rect(0, 0, width, int(30 * s)), cv::Scalar(0), cv::FILLED);
  cv::ellipse(mask, cv::Point(int(80 * s), int(70 * s)), cv::Size(int(40 * s), int(20 * s)), 0, 0,
              360, cv::Scalar(0), cv::FILLED);
  cv::ellipse(mask, cv::Point(int(190 * s), int(90 * s)), cv::Size(int(50 * s), int(25 * s)), 0, 0,
              360, cv::Scalar(0), cv::FILLED);
}

void BM_NetworkForward(benchmark::State& state) {
  cv::setNumThreads(1);
  Inpainter inpainter(kModel);
  const int shape[] = {1, 4, kNetworkHeight, kNetworkWidth};
  cv::Mat blob(4, shape, CV_32F);
  cv::randu(blob, -1, 1);
  for (auto _ : state) benchmark::DoNotOptimize(inpainter.forward(blob).data);
  cv::setNumThreads(-1);
}

void BM_Complete(benchmark::State& state) {
  cv::setNumThreads(1);
  Inpainter inpainter(kModel);
  cv::Mat pano, mask;
  scene(static_cast<int>(state.range(0)), pano, mask);
  for (auto _ : state) benchmark::DoNotOptimize(inpainter.complete(pano, mask).data);
  cv::setNumThreads(-1);
}

void BM_PullPush(benchmark::State& state) {
  cv::setNumThreads(1);
  cv::Mat pano, mask;
  scene(static_cast<int>(state.range(0)), pano, mask);
  for (auto _ : state) benchmark::DoNotOptimize(completePullPush(pano, mask).data);
  cv::setNumThreads(-1);
}

}  // namespace

BENCHMARK(BM_NetworkForward)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Complete)->Arg(256)->Arg(1024)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PullPush)->Arg(256)->Arg(1024)->Unit(benchmark::kMillisecond);
