// One full 640 x 480 mixed-reality frame on the bundled 7-Scenes frame 0: shadow maps (virtual
// and real casters), G-Buffer, lighting, tone mapping, FXAA, read back. Wall time per frame,
// plus the GPU time of each pass (timestamp queries) as counters. Runs on whatever EGL gives:
// llvmpipe on CPU machines, the GPU where there is one.
//   build/benchmarks/bench_render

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

void BM_RenderFrame(benchmark::State& state) {
  static geomr::GlContext context;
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
  geomr::Renderer renderer(context, c.intrinsics);
  const geomr::FrameInput input{c.color, c.depth, normals, {}, *c.cameraToWorld};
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
  state.SetLabel(context.renderer());
}

BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace
