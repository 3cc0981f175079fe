// Speed of depth-to-colour mapping (docs/design.md section 3 step 1) per 640 x 480 frame: the NYU
// Depth v2 frame (real extrinsics, lens distortion on both cameras), a 7-Scenes frame
// (registered: identity extrinsics, no distortion) and the same 7-Scenes frame as an unregistered
// pair (depth focal length 1.109x the colour's, 2.4 cm baseline), with quad splatting on and off,
// on one thread and on OpenCV's default thread count.
//   build/benchmarks/bench_depth_mapping
// The first call per depth camera builds its cached undistorted ray table outside the timed
// loop; BM_RayTableColdNyu times that one-off cost through a changing intrinsics key.

#include <string>

#include <benchmark/benchmark.h>
#include <Eigen/Core>
#include <opencv2/core/utility.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

const geomr::RgbdFrame& nyuFrame() {
  static const geomr::RgbdFrame frame = geomr::openSource(kData + "/rgbd/single/nyu")->read(0);
  return frame;
}

const geomr::RgbdFrame& sevenScenesFrame() {
  static const geomr::RgbdFrame frame =
      geomr::openSource(kData + "/rgbd/7scenes-redkitchen")->read(0);
  return frame;
}

/// Arguments: splat (0 / 1), threads (1, or 0 for OpenCV's default).
void runMapping(benchmark::State& state, const geomr::RgbdFrame& frame) {
  geomr::DepthMappingOptions options;
  options.splat = state.range(0) != 0;
  const int previousThreads = cv::getNumThreads();
  cv::setNumThreads(state.range(1) == 0 ? -1 : static_cast<int>(state.range(1)));
  state.counters["threads"] = cv::getNumThreads();
  for (auto _ : state) {
    benchmark::DoNotOptimize(geomr::mapDepthToColor(
        frame.depth, frame.depthIntrinsics, frame.colorIntrinsics, frame.depthToColor, options));
  }
  cv::setNumThreads(previousThreads);
  state.SetItemsProcessed(state.iterations());
}

void BM_MapDepthNyu(benchmark::State& state) { runMapping(state, nyuFrame()); }
BENCHMARK(BM_MapDepthNyu)
    ->ArgNames({"splat", "threads"})
    ->ArgsProduct({{0, 1}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

void BM_MapDepthSevenScenes(benchmark::State& state) { runMapping(state, sevenScenesFrame()); }
BENCHMARK(BM_MapDepthSevenScenes)
    ->ArgNames({"splat", "threads"})
    ->ArgsProduct({{0, 1}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

/// The 7-Scenes frame as an unregistered pair (what `--calibration` gives): the depth camera's
/// focal length 1.109 times the colour camera's (same principal point, no distortion) and a
/// 2.4 cm horizontal baseline: the colour grid is coarser than the depth grid, as for NYU.
void BM_MapDepthSevenScenesCalibrated(benchmark::State& state) {
  static const geomr::RgbdFrame frame = [] {
    geomr::RgbdFrame f = sevenScenesFrame();
    f.depthIntrinsics = f.colorIntrinsics;
    f.depthIntrinsics.fx *= 1.109;
    f.depthIntrinsics.fy *= 1.109;
    f.depthToColor =
        geomr::RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.024, 0.0, 0.0));
    return f;
  }();
  runMapping(state, frame);
}
BENCHMARK(BM_MapDepthSevenScenesCalibrated)
    ->ArgNames({"splat", "threads"})
    ->ArgsProduct({{0, 1}, {1, 0}})
    ->Unit(benchmark::kMillisecond);

/// One NYU frame with a depth camera the ray cache has not seen (a cx nudged per iteration):
/// the cost of undistorting 640 x 480 rays once, single-threaded, plus the mapping.
void BM_RayTableColdNyu(benchmark::State& state) {
  const geomr::RgbdFrame& frame = nyuFrame();
  const int previousThreads = cv::getNumThreads();
  cv::setNumThreads(1);
  geomr::CameraIntrinsics depthK = frame.depthIntrinsics;
  for (auto _ : state) {
    depthK.cx += 1e-9;
    benchmark::DoNotOptimize(
        geomr::mapDepthToColor(frame.depth, depthK, frame.colorIntrinsics, frame.depthToColor));
  }
  cv::setNumThreads(previousThreads);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RayTableColdNyu)->Unit(benchmark::kMillisecond);

}  // namespace
