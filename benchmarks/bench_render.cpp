// One full 640 x 480 mixed-reality frame on the bundled 7-Scenes frame 0: shadow maps (virtual
// and real casters), G-Buffer, ambient occlusion, lighting, tone mapping, FXAA, read back. Wall
// time per frame, plus the GPU time of each pass (timestamp queries) as counters; and every pass
// as wall time to glFinish (BM_RenderPasses). Runs on whatever EGL gives: llvmpipe on CPU machines,
// the GPU where there is one.
//   build/benchmarks/bench_render

#include <algorithm>
#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/renderer.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/sources/frame_source.hpp"

namespace {

const std::string kData = GEOMR_DATA_DIR;

geomr::GlContext& context() {
  static geomr::GlContext c;
  return c;
}

/// The benchmark frame: 7-Scenes frame 0 conditioned, two virtual objects, a sun, a bump.
struct BenchFrame {
  geomr::CameraIntrinsics intrinsics;
  geomr::FrameInput input;
  geomr::RenderScene scene;
};

BenchFrame benchFrame() {
  const geomr::RgbdFrame raw = geomr::openSource(kData + "/rgbd/7scenes-redkitchen")->read(0);
  const geomr::ConditionedFrame c = geomr::DepthConditioner().process(raw);
  const cv::Mat normals = geomr::estimateNormals(c.depth, c.intrinsics);
  geomr::RenderScene scene;
  geomr::SceneObject ball;
  ball.mesh = std::make_shared<geomr::Mesh>(geomr::makeSphere(0.08f));
  ball.objectToWorld.block<3, 1>(0, 3) = Eigen::Vector3f(-0.4357f, -0.0392f, 1.6766f);
  ball.material.metalness = 1.0f;
  ball.material.roughness = 0.08f;
  geomr::SceneObject torus;
  torus.mesh = std::make_shared<geomr::Mesh>(geomr::makeTorus(0.09f, 0.03f));
  torus.objectToWorld.block<3, 1>(0, 3) = Eigen::Vector3f(-0.7477f, -0.2052f, 2.0781f);
  scene.objects = {ball, torus};
  geomr::Light sun;
  sun.direction = Eigen::Vector3f(0.19f, 0.95f, 0.23f);
  sun.intensity = 1.5f;
  scene.lights = {sun};
  geomr::Manipulation bump;
  bump.field.centre = Eigen::Vector3f(-0.5467f, 0.1281f, 1.5284f);
  bump.field.up = Eigen::Vector3f(0.0275f, -0.8832f, -0.4681f).normalized();
  scene.manipulations = {bump};
  return {c.intrinsics, {c.color, c.depth, normals, {}, *c.cameraToWorld}, scene};
}

void BM_RenderFrame(benchmark::State& state) {
  const BenchFrame b = benchFrame();
  const geomr::FrameInput& input = b.input;
  const geomr::RenderScene& scene = b.scene;
  geomr::Renderer renderer(context(), b.intrinsics);
  renderer.render(scene, input);  // warm-up: shader compilation, mesh upload
  std::map<std::string, double> gpu;
  for (auto _ : state) {
    const geomr::RenderOutput out = renderer.render(scene, input);
    for (const auto& [pass, ms] : out.gpuMs) gpu[pass] += ms;
    benchmark::DoNotOptimize(out.image.data);
  }
  for (const auto& [pass, ms] : gpu) {
    state.counters["gpu_ms_" + pass] =
        benchmark::Counter(ms / static_cast<double>(state.iterations()));
  }
  state.SetLabel(context().renderer());
}

BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

// Every pass as wall time to glFinish (RenderOptions::profilePasses): llvmpipe's timer queries
// do not cover rasterisation. The scene has a sun (2D shadow map); with the first argument 1 also
// a shadowed point light and a glossy relit table; the second argument 0 turns ambient occlusion
// and reflections off. Counters: wall_ms_<pass>, the fastest of the iterations (the machine is
// shared), and wall_ms_frame, their sum.
void BM_RenderPasses(benchmark::State& state) {
  BenchFrame b = benchFrame();
  if (state.range(0) == 1) {
    geomr::Light lamp;
    lamp.type = geomr::Light::Type::Point;
    lamp.position = Eigen::Vector3f(-0.5f, -0.5f, 1.2f);
    lamp.intensity = 0.5f;
    lamp.range = 4.0f;
    b.scene.lights.push_back(lamp);
    geomr::RealMaterial glossy;
    glossy.relight = true;
    glossy.material.roughness = 0.1f;
    b.scene.realMaterials = {glossy};
  }
  geomr::RenderOptions o;
  o.profilePasses = true;
  o.reflections.enabled = state.range(1) != 0;
  o.ambientOcclusion.enabled = state.range(1) != 0;
  geomr::Renderer renderer(context(), b.intrinsics, o);
  renderer.render(b.scene, b.input);  // warm-up: shader compilation, mesh upload
  std::map<std::string, double> best;
  for (auto _ : state) {
    const geomr::RenderOutput out = renderer.render(b.scene, b.input);
    for (const auto& [pass, ms] : out.wallMs) {
      const auto it = best.find(pass);
      best[pass] = it == best.end() ? ms : std::min(it->second, ms);
    }
  }
  double frame = 0.0;
  for (const auto& [pass, ms] : best) {
    state.counters["wall_ms_" + pass] = benchmark::Counter(ms);
    frame += ms;
  }
  state.counters["wall_ms_frame"] = benchmark::Counter(frame);
  state.SetLabel(context().renderer());
}

BENCHMARK(BM_RenderPasses)
    ->Args({0, 1})
    ->Args({1, 1})
    ->Args({0, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(6);

}  // namespace
