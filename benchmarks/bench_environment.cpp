// Environment estimation and probe filtering, CPU reference and GL path, per frame on a real
// 640x480 Kinect v1 colour frame (7-Scenes redkitchen frame 0, with its pose):
//  - single image (docs/design.md section 9.1: flip + ten perspective warps) vs LUT (9.2: one fetch
//  per texel),
//    512 px faces, on the inverse-tone-mapped image; inverse tone mapping alone;
//  - stitching (9.3) of one frame into 256 px faces;
//  - refiltering the probe (GGX specular 256 px, 7 mips, 32 samples + SH2 diffuse 128 px);
//  - the DFG table (128 x 128, 1024 samples), computed once per run.
// CPU benchmarks with 1 and 2 OpenCV threads (the argument). BM_Gl* run on the headless EGL
// context (llvmpipe without a GPU) with manual time = the GL_TIME_ELAPSED query of the draws and
// counters draw_wall_ms (the same draws to glFinish), upload_ms (the camera image or environment,
// glFinish) and cpu_ms (SH2 on the CPU); on llvmpipe the query covers the binning of a draw but
// not its rasterisation, so draw_wall_ms is the number to compare with the CPU rows.
//   build/benchmarks/bench_environment --benchmark_min_time=0.3

#include <cmath>
#include <memory>
#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/core/image_io.hpp"
#include "geomr/environment/gl_environment.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/single_image.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/gl_ibl.hpp"
#include "geomr/lighting/ibl.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kFolder = std::string(GEOMR_DATA_DIR) + "/rgbd/7scenes-redkitchen";

const geomr::RgbdFrame& frame() {
  static const geomr::RgbdFrame f = geomr::openSource(kFolder)->read(0);
  return f;
}

const cv::Mat& hdr() {
  static const cv::Mat h = geomr::srgb8ToRadiance(frame().color);
  return h;
}

geomr::SingleImageOptions faces512() {
  geomr::SingleImageOptions o;
  o.faceSize = 512;
  return o;
}

/// The process's GL context, or null (with the reason) when EGL cannot make one.
geomr::GlContext* glContext(std::string* why = nullptr) {
  static std::string reason;
  static std::unique_ptr<geomr::GlContext> context = [] {
    try {
      return std::make_unique<geomr::GlContext>();
    } catch (const std::exception& e) {
      reason = e.what();
      return std::unique_ptr<geomr::GlContext>();
    }
  }();
  if (why) *why = reason;
  return context.get();
}

/// Manual time and counters of one GL iteration (see the top of the file).
void recordGl(benchmark::State& state, const geomr::GlTiming& t, double& wall, double& upload,
              double& cpu, int& n) {
  // An invalid query (NaN, llvmpipe's first of a program) falls back to the wall time.
  const double gpu = std::isnan(t.drawGpuMs) ? t.drawWallMs : t.drawGpuMs;
  state.SetIterationTime(gpu * 1e-3);
  wall += t.drawWallMs;
  upload += t.uploadMs;
  cpu += t.cpuMs;
  ++n;
}

void setGlCounters(benchmark::State& state, double wall, double upload, double cpu, int n) {
  if (n == 0) return;
  state.counters["draw_wall_ms"] = wall / n;
  state.counters["upload_ms"] = upload / n;
  state.counters["cpu_ms"] = cpu / n;
  state.SetLabel(glContext()->renderer());
}

void BM_InverseToneMap(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::srgb8ToRadiance(frame().color));
}
BENCHMARK(BM_InverseToneMap)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_SingleImage512(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::estimateSingleImage(hdr(), faces512()));
}
BENCHMARK(BM_SingleImage512)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_Lut512(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  const geomr::LookupTexture lut = geomr::LookupTexture::build(hdr().size(), faces512());
  geomr::Cubemap out;
  for (auto _ : state) {
    lut.apply(hdr(), out);
    benchmark::DoNotOptimize(out.faces[0].data);
  }
}
BENCHMARK(BM_Lut512)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_LutBuild512(benchmark::State& state) {
  cv::setNumThreads(1);
  for (auto _ : state)
    benchmark::DoNotOptimize(geomr::LookupTexture::build(hdr().size(), faces512()));
}
BENCHMARK(BM_LutBuild512)->Unit(benchmark::kMillisecond);

void BM_Stitch256(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  geomr::StitchingOptions o;
  o.faceSize = 256;
  geomr::Stitcher stitcher(o);
  for (auto _ : state) stitcher.add(hdr(), frame().colorIntrinsics, *frame().cameraToWorld);
}
BENCHMARK(BM_Stitch256)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

/// The environment the refilter benchmarks filter: stitched frame 0 over its LUT, 256 px.
const geomr::Cubemap& probeEnvironment() {
  static const geomr::Cubemap env = [] {
    geomr::StitchingOptions so;
    so.faceSize = 256;
    geomr::Stitcher stitcher(so);
    stitcher.add(hdr(), frame().colorIntrinsics, *frame().cameraToWorld);
    geomr::SingleImageOptions o;
    o.faceSize = 256;
    return stitcher.composite(geomr::LookupTexture::build(hdr().size(), o).apply(hdr()));
  }();
  return env;
}

void BM_RefilterProbe(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  const geomr::Cubemap& env = probeEnvironment();
  geomr::PrefilterOptions o;
  o.dfgSize = 0;
  geomr::PrefilteredEnvironment probe;
  for (auto _ : state) geomr::refilterEnvironment(probe, env, o);
}
BENCHMARK(BM_RefilterProbe)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_GlLut512(benchmark::State& state) {
  std::string why;
  geomr::GlContext* context = glContext(&why);
  if (!context) return state.SkipWithError(why.c_str());
  const geomr::LutFormat format =
      state.range(0) == 16 ? geomr::LutFormat::Rg16f : geomr::LutFormat::Rg32f;
  geomr::GlLookupTexture lut(*context, geomr::LookupTexture::build(hdr().size(), faces512()),
                             format);
  lut.render(hdr());  // warm-up: shader variants, the first query
  double wall = 0, upload = 0, cpu = 0;
  int n = 0;
  for (auto _ : state) {
    lut.render(hdr());
    recordGl(state, lut.lastTiming(), wall, upload, cpu, n);
  }
  setGlCounters(state, wall, upload, cpu, n);
}
// Argument: 16 = RG16F (thesis), 32 = RG32F.
// Fixed iteration counts: llvmpipe's queries are far below the real time (see the top), and
// Google Benchmark would run until they add up to the minimum time.
BENCHMARK(BM_GlLut512)
    ->Arg(16)
    ->Arg(32)
    ->UseManualTime()
    ->Iterations(40)
    ->Unit(benchmark::kMillisecond);

void BM_GlStitch256(benchmark::State& state) {
  std::string why;
  geomr::GlContext* context = glContext(&why);
  if (!context) return state.SkipWithError(why.c_str());
  geomr::StitchingOptions o;
  o.faceSize = 256;
  geomr::GlStitcher stitcher(*context, o);
  stitcher.add(hdr(), frame().colorIntrinsics, *frame().cameraToWorld);  // warm-up
  double wall = 0, upload = 0, cpu = 0;
  int n = 0;
  for (auto _ : state) {
    stitcher.add(hdr(), frame().colorIntrinsics, *frame().cameraToWorld);
    recordGl(state, stitcher.lastTiming(), wall, upload, cpu, n);
  }
  setGlCounters(state, wall, upload, cpu, n);
}
BENCHMARK(BM_GlStitch256)->UseManualTime()->Iterations(100)->Unit(benchmark::kMillisecond);

void BM_GlRefilterProbe(benchmark::State& state) {
  std::string why;
  geomr::GlContext* context = glContext(&why);
  if (!context) return state.SkipWithError(why.c_str());
  geomr::PrefilterOptions o;
  o.dfgSize = 0;
  // Argument 0: SH2 diffuse on the CPU (default); 1: importance-sampled diffuse on GL.
  if (state.range(0) == 1) o.diffuse = geomr::DiffuseMethod::ImportanceSampled;
  geomr::GlPrefilter prefilter(*context);
  geomr::PrefilteredEnvironment probe;
  prefilter.refilter(probe, probeEnvironment(), o);  // warm-up
  double wall = 0, upload = 0, cpu = 0;
  int n = 0;
  for (auto _ : state) {
    prefilter.refilter(probe, probeEnvironment(), o);
    recordGl(state, prefilter.lastTiming(), wall, upload, cpu, n);
  }
  setGlCounters(state, wall, upload, cpu, n);
}
BENCHMARK(BM_GlRefilterProbe)
    ->Arg(0)
    ->Arg(1)
    ->UseManualTime()
    ->Iterations(4)
    ->Unit(benchmark::kMillisecond);

void BM_Dfg128(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::computeDfg(128, 1024));
}
BENCHMARK(BM_Dfg128)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
