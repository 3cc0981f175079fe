// TSDF fusion on the bundled real 7-Scenes frames (rgbd/7scenes-redkitchen, 16 frames) at 1 cm
// voxels, 4 cm truncation: integrate one frame into a volume that already holds the sequence
// (steady state), ray cast one view, extract the whole mesh. Arg 0: TBB thread count (0 = all
// cores). BM_Integrate reports allocate_ms (copying the depth, finding and allocating the touched
// blocks) and update_ms (the voxel update); the observation weights run beside the allocation.
// At 1 thread the CPU column is the work per frame, less disturbed by other jobs than the wall.
//   build/benchmarks/bench_fusion
// The side-by-side comparison with Open3D is scripts/bench_fusion.sh.

#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <opencv2/core.hpp>

#include "geomr/fusion/tsdf_volume.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

const std::vector<geomr::RgbdFrame>& frames() {
  static const std::vector<geomr::RgbdFrame> all = [] {
    std::vector<geomr::RgbdFrame> f;
    auto source = geomr::openSource(kData + "/rgbd/7scenes-redkitchen");
    while (auto frame = source->next()) f.push_back(*frame);
    return f;
  }();
  return all;
}

std::unique_ptr<tbb::global_control> threads(const benchmark::State& state) {
  if (state.range(0) == 0) return nullptr;
  return std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               static_cast<std::size_t>(state.range(0)));
}

std::unique_ptr<geomr::TsdfVolume> fused(const geomr::TsdfVolumeOptions& o) {
  auto volume = std::make_unique<geomr::TsdfVolume>(o);
  for (const auto& f : frames())
    volume->integrate(f.depth, f.depthIntrinsics, *f.cameraToWorld, f.color);
  return volume;
}

void BM_Integrate(benchmark::State& state, bool exact) {
  const auto control = threads(state);
  geomr::TsdfVolumeOptions o;
  o.interpolateDepth = exact;
  o.angleWeighting = exact;
  auto volume = fused(o);
  std::size_t i = 0;
  double allocate = 0, update = 0, blocks = 0;
  for (auto _ : state) {
    const auto& f = frames()[i++ % frames().size()];
    const auto s = volume->integrate(f.depth, f.depthIntrinsics, *f.cameraToWorld, f.color);
    allocate += s.allocateMs;
    update += s.updateMs;
    blocks += double(s.blocks);
  }
  const double n = double(state.iterations());
  state.counters["allocate_ms"] = allocate / n;
  state.counters["update_ms"] = update / n;
  state.counters["blocks"] = blocks / n;
}
BENCHMARK_CAPTURE(BM_Integrate, default, true)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Integrate, open3d_like, false)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_RayCast(benchmark::State& state) {
  const auto control = threads(state);
  auto volume = fused({});
  const auto& f = frames()[8];
  for (auto _ : state) {
    const auto r = volume->rayCast(f.depthIntrinsics, *f.cameraToWorld);
    benchmark::DoNotOptimize(r.depth.data);
  }
}
BENCHMARK(BM_RayCast)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

/// The ray cast at the camera's resolution scaled by `scale` (tracking's model views), with the
/// depth-only settings the tracker uses (no colour); Arg 0 is the thread count as above.
void BM_RayCastResolution(benchmark::State& state, double scale) {
  const auto control = threads(state);
  auto volume = fused({});
  const auto& f = frames()[8];
  const geomr::CameraIntrinsics k = f.depthIntrinsics.scaled(scale);
  geomr::RayCastOptions ro;
  ro.color = false;
  std::size_t hits = 0;
  for (auto _ : state) {
    const auto r = volume->rayCast(k, *f.cameraToWorld, ro);
    hits = std::size_t(cv::countNonZero(r.depth));
    benchmark::DoNotOptimize(r.depth.data);
  }
  state.counters["hit_fraction"] = double(hits) / double(k.width * k.height);
}
BENCHMARK_CAPTURE(BM_RayCastResolution, 640x480, 1.0)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_RayCastResolution, 320x240, 0.5)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond);

void BM_ExtractMesh(benchmark::State& state, bool incremental) {
  const auto control = threads(state);
  auto volume = fused({});
  const auto& f = frames()[15];
  std::size_t triangles = 0;
  for (auto _ : state) {
    if (incremental) {
      // One new frame, then the mesh: only its blocks are meshed again.
      state.PauseTiming();
      volume->integrate(f.depth, f.depthIntrinsics, *f.cameraToWorld, f.color);
      state.ResumeTiming();
    } else {
      state.PauseTiming();
      volume = fused({});
      state.ResumeTiming();
    }
    triangles = volume->extractMesh().triangleCount();
  }
  state.counters["triangles"] = double(triangles);
}
BENCHMARK_CAPTURE(BM_ExtractMesh, full, false)
    ->Arg(0)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK_CAPTURE(BM_ExtractMesh, after_one_frame, true)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace
