// Guided filter speed on a real 640x480 Kinect v1 depth frame (7-Scenes redkitchen frame 0, metres,
// 0 invalid), r = 8: GeoMR's fused validity-masked filter (exact, and the fast variant of He and
// Sun 2015 with s = 2, 4) against cv::ximgproc::guidedFilter, each with 1 and 2 OpenCV threads.
// Self-guided depth uses eps = 1e-4 m^2; the grey-guided runs use eps = 1e-3 on grey in [0, 1].
// ximgproc ignores the holes (0 counts as depth), GeoMR excludes them; on a hole-free image the
// two give the same output (tests/conditioning/test_guided_filter.cpp).
//   build/benchmarks/bench_guided_filter --benchmark_min_time=0.2
// ximgproc allocates about ten frame-sized buffers per call; where glibc hands them back to the
// system after each call (its default thresholds, depending on what ran before), every call
// pays page faults for them, which on a virtual machine can cost more than the filter itself.
// To time ximgproc's arithmetic alone, keep the memory in the process:
//   MALLOC_MMAP_THRESHOLD_=268435456 MALLOC_TRIM_THRESHOLD_=1073741824 build/benchmarks/...
// GeoMR keeps its scratch memory per thread and allocates only the output.

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc.hpp>

#include "geomr/conditioning/guided_filter.hpp"

namespace {

const std::string kFrame = std::string(GEOMR_DATA_DIR) + "/rgbd/7scenes-redkitchen/frame-000000";
constexpr int kRadius = 8;
constexpr double kEpsDepth = 1e-4;
constexpr double kEpsGrey = 1e-3;

const cv::Mat& depthMetres() {
  static const cv::Mat depth = [] {
    const cv::Mat mm = cv::imread(kFrame + ".depth.png", cv::IMREAD_UNCHANGED);
    cv::Mat m;
    mm.convertTo(m, CV_32F, 1e-3);
    m.setTo(0.f, mm == 65535);  // 7-Scenes' second invalid marker
    return m;
  }();
  return depth;
}

const cv::Mat& colourRgb() {
  static const cv::Mat rgb = [] {
    cv::Mat bgr = cv::imread(kFrame + ".color.jpg", cv::IMREAD_COLOR);
    cv::Mat out;
    cv::cvtColor(bgr, out, cv::COLOR_BGR2RGB);
    if (out.size() != depthMetres().size()) cv::resize(out, out, depthMetres().size());
    return out;
  }();
  return rgb;
}

/// The grey guide GeoMR derives from RGB, prepared once for ximgproc.
const cv::Mat& greyGuide() {
  static const cv::Mat grey = [] {
    cv::Mat f, g;
    colourRgb().convertTo(f, CV_32F, 1.0 / 255.0);
    cv::cvtColor(f, g, cv::COLOR_RGB2GRAY);
    return g;
  }();
  return grey;
}

geomr::GuidedFilterOptions options(double eps, int subsample) {
  geomr::GuidedFilterOptions o;
  o.radius = kRadius;
  o.eps = eps;
  o.subsample = subsample;
  return o;
}

void setThreads(benchmark::State& state, int arg) {
  cv::setNumThreads(static_cast<int>(state.range(arg)));
  state.counters["threads"] = static_cast<double>(state.range(arg));
}

void BM_GeomrGuidedExact(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  for (auto _ : state)
    benchmark::DoNotOptimize(geomr::guidedFilter(depth, cv::Mat(), options(kEpsDepth, 1)));
}
BENCHMARK(BM_GeomrGuidedExact)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_GeomrGuidedFast(benchmark::State& state) {
  setThreads(state, 1);
  const cv::Mat& depth = depthMetres();
  const auto o = options(kEpsDepth, static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::guidedFilter(depth, cv::Mat(), o));
}
BENCHMARK(BM_GeomrGuidedFast)
    ->ArgNames({"s", "threads"})
    ->ArgsProduct({{2, 4}, {1, 2}})
    ->Unit(benchmark::kMillisecond);

void BM_XimgprocGuided(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  cv::Mat out;
  for (auto _ : state) {
    cv::ximgproc::guidedFilter(depth, depth, out, kRadius, kEpsDepth, -1);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_XimgprocGuided)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// Colour-guided: GeoMR converts the RGB guide to grey inside the timed call.

void BM_GeomrGuidedExactColour(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  for (auto _ : state) {
    benchmark::DoNotOptimize(geomr::guidedFilter(depth, colourRgb(), options(kEpsGrey, 1)));
  }
}
BENCHMARK(BM_GeomrGuidedExactColour)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);

/// One GuidedFilter for many inputs with the same guide (the guide conversion is done once).
void BM_GeomrGuidedExactColourReused(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  const geomr::GuidedFilter filter(colourRgb(), options(kEpsGrey, 1));
  for (auto _ : state) benchmark::DoNotOptimize(filter.filter(depth));
}
BENCHMARK(BM_GeomrGuidedExactColourReused)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);

void BM_GeomrGuidedFastColour(benchmark::State& state) {
  setThreads(state, 1);
  const cv::Mat& depth = depthMetres();
  const auto o = options(kEpsGrey, static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::guidedFilter(depth, colourRgb(), o));
}
BENCHMARK(BM_GeomrGuidedFastColour)
    ->ArgNames({"s", "threads"})
    ->ArgsProduct({{2, 4}, {1, 2}})
    ->Unit(benchmark::kMillisecond);

/// ximgproc with the grey float guide (prepared outside the timed loop): the same output as
/// BM_GeomrGuidedExactColour on hole-free depth.
void BM_XimgprocGuidedGrey(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  cv::Mat out;
  for (auto _ : state) {
    cv::ximgproc::guidedFilter(greyGuide(), depth, out, kRadius, kEpsGrey, -1);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_XimgprocGuidedGrey)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

/// ximgproc with the 3-channel colour guide (the 3x3-covariance colour filter, TPAMI 2013 Eq. 19):
/// a different, costlier filter, listed for scale only.
void BM_XimgprocGuidedColour3(benchmark::State& state) {
  setThreads(state, 0);
  const cv::Mat& depth = depthMetres();
  cv::Mat guide;
  colourRgb().convertTo(guide, CV_32F, 1.0 / 255.0);
  cv::Mat out;
  for (auto _ : state) {
    cv::ximgproc::guidedFilter(guide, depth, out, kRadius, kEpsGrey, -1);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_XimgprocGuidedColour3)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);

}  // namespace
