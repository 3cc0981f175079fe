// Environment estimation and probe filtering on the CPU (the GL path comes later), per frame on a
// real 640x480 Kinect v1 colour frame (7-Scenes redkitchen frame 0, with its pose):
//  - single image (SPEC 9.1: flip + ten perspective warps) vs LUT (9.2: one fetch per texel),
//    512 px faces, on the inverse-tone-mapped image; inverse tone mapping alone;
//  - stitching (9.3) of one frame into 256 px faces;
//  - refiltering the probe (GGX specular 256 px, 7 mips, 32 samples + SH2 diffuse 128 px);
//  - the DFG table (128 x 128, 1024 samples), computed once per run.
// Each with 1 and 2 OpenCV threads (the argument).
//   build/benchmarks/bench_environment --benchmark_min_time=0.3

#include <string>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/single_image.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/environment/tone_mapping.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/ibl.hpp"
#include "geomr/reconstruction/frame_source.hpp"
#include "geomr/reconstruction/image_io.hpp"

namespace {

const std::string kFolder = std::string(GEOMR_DATA_DIR) + "/rgbd/7scenes-redkitchen";

const geomr::RgbdFrame& frame() {
  static const geomr::RgbdFrame f = geomr::openSource(kFolder)->read(0);
  return f;
}

const cv::Mat& hdr() {
  static const cv::Mat h = geomr::inverseToneMap(frame().color);
  return h;
}

geomr::SingleImageOptions faces512() {
  geomr::SingleImageOptions o;
  o.faceSize = 512;
  return o;
}

void BM_InverseToneMap(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::inverseToneMap(frame().color));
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

void BM_RefilterProbe(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  geomr::StitchingOptions so;
  so.faceSize = 256;
  geomr::Stitcher stitcher(so);
  stitcher.add(hdr(), frame().colorIntrinsics, *frame().cameraToWorld);
  const geomr::Cubemap env = stitcher.composite(
      geomr::rotateCubemap(geomr::LookupTexture::build(hdr().size(),
                                                       [] {
                                                         geomr::SingleImageOptions o;
                                                         o.faceSize = 256;
                                                         return o;
                                                       }())
                               .apply(hdr()),
                           cv::Matx33f::eye()));
  geomr::PrefilterOptions o;
  o.dfgSize = 0;
  geomr::PrefilteredEnvironment probe;
  for (auto _ : state) geomr::refilterEnvironment(probe, env, o);
}
BENCHMARK(BM_RefilterProbe)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_Dfg128(benchmark::State& state) {
  cv::setNumThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(geomr::computeDfg(128, 1024));
}
BENCHMARK(BM_Dfg128)->Arg(2)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace
