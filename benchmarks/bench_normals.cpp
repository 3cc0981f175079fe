// Normals of one conditioned 640 x 480 7-Scenes frame per method, one OpenCV thread: GeoMR's
// estimateNormals against the PCL and OpenCV references (window 7); full plane detection, the
// tracked frames between detections, blending, and the whole normals stage amortised over the
// 16 bundled frames (detection every 10 frames).
//   build/benchmarks/bench_normals

#include <time.h>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/normals/normal_baselines.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/normals/plane_blended_normals.hpp"
#include "geomr/normals/plane_detection.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

const geomr::ConditionedFrame& frame() {
  static const geomr::ConditionedFrame f = geomr::DepthConditioner().process(
      geomr::openSource(kData + "/rgbd/7scenes-redkitchen")->read(0));
  return f;
}

const std::vector<geomr::ConditionedFrame>& sequence() {
  static const std::vector<geomr::ConditionedFrame> frames = [] {
    std::vector<geomr::ConditionedFrame> out;
    auto source = geomr::openSource(kData + "/rgbd/7scenes-redkitchen");
    geomr::DepthConditioner conditioner;
    for (std::size_t i = 0; i < *source->info().frameCount; ++i) {
      out.push_back(conditioner.process(source->read(i)));
      out.back().color = out.back().color.clone();  // keep no view into a dropped frame
    }
    return out;
  }();
  return frames;
}

void BM_Ours(benchmark::State& state, geomr::NormalMethod method, int radius, int smoothing) {
  cv::setNumThreads(1);
  const geomr::ConditionedFrame& f = frame();
  geomr::NormalEstimationOptions o;
  o.method = method;
  o.radius = radius;
  o.smoothing = smoothing;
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

/// Full detection (PCL segmentation on the 2x subsampled cloud, merging, Ceres refinement,
/// full-resolution labelling) of one frame.
void BM_DetectPlanes(benchmark::State& state) {
  cv::setNumThreads(1);
  const geomr::ConditionedFrame& f = frame();
  std::size_t planes = 0;
  for (auto _ : state) {
    const geomr::PlaneDetection d = geomr::detectPlanes(f.depth, f.intrinsics);
    planes = d.planes.size();
    benchmark::DoNotOptimize(d.labels.data);
  }
  state.counters["planes"] = static_cast<double>(planes);
  cv::setNumThreads(-1);
}

/// CPU time of the calling thread in milliseconds (the stage runs on it: one OpenCV thread).
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

/// The whole normals stage (normals, planes, blending) per frame over the sequence, full
/// detection every `detectEvery` frames and tracking with poses in between. Counters in CPU
/// milliseconds of the benchmark thread per frame: detection frames, tracked frames, amortised.
void BM_PlaneBlendedNormalsAmortised(benchmark::State& state) {
  cv::setNumThreads(1);
  const auto& frames = sequence();
  geomr::PlaneBlendedNormalsOptions options;
  options.planes.detectEvery = static_cast<int>(state.range(0));
  double detectCpu = 0, trackCpu = 0, stageMs[3] = {0, 0, 0};
  std::size_t detectFrames = 0, trackFrames = 0;
  for (auto _ : state) {
    geomr::PlaneBlendedNormals stage(options);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const double start = threadCpuMs();
      const auto r = stage.process(frames[i].depth, frames[i].intrinsics, frames[i].cameraToWorld);
      const double ms = threadCpuMs() - start;
      benchmark::DoNotOptimize(r.normals.data);
      if (i % static_cast<std::size_t>(options.planes.detectEvery) == 0) {
        detectCpu += ms, ++detectFrames;
      } else {
        trackCpu += ms, ++trackFrames;
        stageMs[0] += r.normalsMs, stageMs[1] += r.planesMs, stageMs[2] += r.blendMs;
      }
    }
  }
  const double detectMs = detectCpu / detectFrames,
               trackMs = trackFrames ? trackCpu / trackFrames : 0;
  state.counters["detect_frame_ms"] = detectMs;
  state.counters["tracked_frame_ms"] = trackMs;
  // Shares of a tracked frame's (wall-clock) time: normals, planes, blending.
  const double stages = stageMs[0] + stageMs[1] + stageMs[2];
  state.counters["share_normals"] = stageMs[0] / stages;
  state.counters["share_planes"] = stageMs[1] / stages;
  state.counters["share_blend"] = stageMs[2] / stages;
  // Amortised over a long sequence: one detection frame per detectEvery frames.
  state.counters["amortised_ms"] =
      (detectMs + (options.planes.detectEvery - 1) * trackMs) / options.planes.detectEvery;
  cv::setNumThreads(-1);
}

BENCHMARK_CAPTURE(BM_Ours, CentralDifferenceR1, geomr::NormalMethod::CentralDifference, 1, 0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Ours, SmoothedDifferenceR3S3, geomr::NormalMethod::CentralDifference, 3, 3)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Ours, LeastSquaresR1, geomr::NormalMethod::LeastSquares, 1, 0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Ours, LeastSquaresR3, geomr::NormalMethod::LeastSquares, 3, 0)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DetectPlanes)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlaneBlendedNormalsAmortised)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->Arg(10)
    ->Arg(30);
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
