#include "geomr/pipeline/mixed_reality_pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/ibl.hpp"

namespace geomr {

namespace {

bool isPowerOfTwo(int n) { return n > 0 && (n & (n - 1)) == 0; }

/// The probe filters for an estimate of `faceSize` texels per face: the specular mip 0 at the
/// estimate's size, mips down to 4 texels (at most 7), a diffuse probe of at most 32 texels.
PrefilterOptions probeFilterOptions(int faceSize) {
  PrefilterOptions o;
  o.specular.size = faceSize;
  o.specular.levels = std::min(7, 1 + static_cast<int>(std::log2(faceSize)));
  o.irradianceSize = std::min(32, faceSize);
  return o;
}

/// Mean luminance of the camera image's radiance as the renderer sees it (the camera response's
/// inverse, over the display exposure), on every 4th pixel of every 4th row.
float meanCameraRadiance(const cv::Mat& colorRgb, const CameraResponse& camera, float exposure) {
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < colorRgb.rows; y += 4) {
    for (int x = 0; x < colorRgb.cols; x += 4) {
      sum += luminance709(camera.pixelRadiance(colorRgb.at<cv::Vec3b>(y, x))) / exposure;
      ++n;
    }
  }
  return n ? static_cast<float>(sum / n) : 0.0f;
}

/// Mean luminance of the diffuse probe's faces: the cosine-weighted mean radiance around each
/// normal, the ambient level a diffuse surface sees.
float meanIrradiance(const EnvironmentMaps& maps) {
  double sum = 0.0;
  for (const cv::Mat& face : maps.irradiance) sum += luminance709(cv::mean(face));
  return maps.irradiance.empty() ? 0.0f : static_cast<float>(sum / maps.irradiance.size());
}

/// The light fit and the environment estimation linearise the camera image with the renderer's
/// camera response: one response for the whole pipeline.
MixedRealityPipelineOptions withOneCameraResponse(MixedRealityPipelineOptions o) {
  o.lightEstimation.camera = o.render.camera;
  if (o.estimatedEnvironment) o.estimatedEnvironment->estimator.camera = o.render.camera;
  return o;
}

/// The largest 8-connected component of `mask` (CV_8UC1): a plane's surface without the
/// scattered pixels of other objects that happen to lie in the same infinite plane (a chair's
/// top rail at the height of the table).
cv::Mat largestComponent(const cv::Mat& mask) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int i = 1; i < n; ++i) {
    if (best == 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) {
      best = i;
    }
  }
  return best > 0 ? labels == best : cv::Mat::zeros(mask.size(), CV_8UC1);
}

/// `input` resized to the renderer's grid `k`: colour area-averaged; depth, normals and regions
/// nearest, so that no depth or normal is blended across an edge.
FrameInput scaledInput(const FrameInput& input, const CameraIntrinsics& k) {
  const cv::Size size(k.width, k.height);
  FrameInput out;
  cv::resize(input.color, out.color, size, 0, 0, cv::INTER_AREA);
  cv::resize(input.depth, out.depth, size, 0, 0, cv::INTER_NEAREST);
  cv::resize(input.normals, out.normals, size, 0, 0, cv::INTER_NEAREST);
  if (!input.regions.empty()) cv::resize(input.regions, out.regions, size, 0, 0, cv::INTER_NEAREST);
  out.cameraToWorld = input.cameraToWorld;
  return out;
}

const MixedRealityPipelineOptions& validated(const MixedRealityPipelineOptions& o) {
  o.validate();
  return o;
}

void requireNormals(const FrameResult& frame, const char* stage) {
  if (!frame.normals) {
    throw PreconditionError(std::string("MixedRealityPipeline::") + stage +
                            ": the frame has no normals (call computeNormals first)");
  }
}

}  // namespace

void EstimatedEnvironmentOptions::validate() const {
  estimator.validate();
  if (!isPowerOfTwo(estimator.faceSize) || estimator.faceSize < 8) {
    throw PreconditionError("EstimatedEnvironmentOptions: faceSize " +
                            std::to_string(estimator.faceSize) +
                            " (expected a power of two >= 8: the probe's mip chain)");
  }
  if (refilterEvery < 1) {
    throw PreconditionError("EstimatedEnvironmentOptions: refilterEvery must be >= 1");
  }
}

void MixedRealityPipelineOptions::validate() const {
  conditioning.validate();
  normals.normals.validate();
  normals.planes.validate();
  normals.blending.validate();
  render.validate();
  if (tracking) tracking->validate();
  lightEstimation.validate();
  if (estimatedEnvironment) estimatedEnvironment->validate();
  if (!(renderScale > 0.0 && renderScale <= 1.0)) {
    throw PreconditionError("MixedRealityPipelineOptions: renderScale " +
                            std::to_string(renderScale) + " (expected a number in (0, 1])");
  }
  if (lightEstimationEvery < 1) {
    throw PreconditionError("MixedRealityPipelineOptions: lightEstimationEvery must be >= 1");
  }
  if (!stages.normals && (stages.render || stages.lightEstimation)) {
    throw PreconditionError(
        "MixedRealityPipelineOptions: rendering and light estimation need the normals stage");
  }
}

struct MixedRealityPipeline::Impl {
  Impl(GlContext& c, const Options& o);

  void setScene(const MixedRealityScene& s);
  /// The tracked pose and its timings into `result`; returns the frame at that pose.
  RgbdFrame trackAndFuse(const RgbdFrame& frame, FrameResult& result);
  void refilterProbe(FrameResult& frame);
  float ambientRadiance(const FrameResult& frame) const;
  /// Region index per pixel of the conditioned frame (empty: no regions): the rectangles, then
  /// the planes of `planes` (the frame's detection) that the plane regions select.
  cv::Mat regionMask(cv::Size size, const PlaneDetection& planes);

  GlContext& context;
  Options options;
  DepthConditioner conditioner;
  PlaneBlendedNormals planeNormals;
  MainLightTracker tracker;
  std::optional<CameraTracker> cameraTracker;  // with options.tracking
  MixedRealityScene input;                     // as given
  RenderScene scene;       // as rendered: regions, estimated lights and environment applied
  cv::Mat regions;         // CV_8UC1 region index per pixel of the rectangles (empty: none)
  std::size_t frames = 0;  // frames conditioned
  std::unique_ptr<Renderer> renderer;
  std::unique_ptr<EnvironmentEstimator> environment;
  std::unique_ptr<GlPrefilter> prefilter;
  std::optional<PrefilteredEnvironment> probe;
  std::shared_ptr<const EnvironmentMaps> maps;  // the probe in the renderer's layout
  float environmentRadiance = 0.0f;             // meanIrradiance(*maps)
};

MixedRealityPipeline::Impl::Impl(GlContext& c, const Options& o)
    : context(c),
      options(validated(withOneCameraResponse(o))),
      conditioner(o.conditioning),
      planeNormals(o.normals),
      tracker(options.lightEstimation) {
  if (options.tracking) cameraTracker.emplace(*options.tracking);
  if (options.estimatedEnvironment) {
    // The GL backend renders in the pipeline's context, between frames.
    environment =
        std::make_unique<EnvironmentEstimator>(options.estimatedEnvironment->estimator, &context);
  }
}

void MixedRealityPipeline::Impl::setScene(const MixedRealityScene& s) {
  for (std::size_t i : s.estimatedLights) {
    if (i >= s.scene.lights.size()) {
      throw PreconditionError("MixedRealityPipeline: estimated light " + std::to_string(i) +
                              " of a scene with " + std::to_string(s.scene.lights.size()) +
                              " lights");
    }
    if (s.scene.lights[i].type != Light::Type::Directional) {
      throw PreconditionError("MixedRealityPipeline: estimated light " + std::to_string(i) +
                              " must be directional");
    }
  }
  input = s;
  scene = s.scene;
  scene.realMaterials.resize(1);
  for (const RealRegion& r : s.regions) scene.realMaterials.push_back(r.material);
  if (maps) {
    scene.environment.source = Environment::Source::Maps;
    scene.environment.maps = maps;
  }
  regions.release();
}

RgbdFrame MixedRealityPipeline::Impl::trackAndFuse(const RgbdFrame& frame, FrameResult& result) {
  Stopwatch clock;
  result.tracking = cameraTracker->track(frame);
  const double totalMs = clock.elapsedMs();
  result.cpuMs.fusionMs = result.tracking->integrateMs;
  result.cpuMs.trackingMs = std::max(0.0, totalMs - result.tracking->integrateMs);
  RgbdFrame posed = frame;  // shares the pixels
  posed.cameraToWorld = result.tracking->cameraToWorld;
  return posed;
}

void MixedRealityPipeline::Impl::refilterProbe(FrameResult& frame) {
  const Cubemap estimate = environment->environment();
  const PrefilterOptions filter =
      probeFilterOptions(options.estimatedEnvironment->estimator.faceSize);
  // The probe is refiltered on the GPU (GGX mips; SH2 diffuse on the CPU); the DFG table, which
  // does not depend on the environment, is made once.
  if (!probe) {
    probe.emplace();
    if (filter.dfgSize > 0) probe->dfg = computeDfg(filter.dfgSize, filter.dfgSamples);
    prefilter = std::make_unique<GlPrefilter>(context);
  }
  prefilter->refilter(*probe, estimate, filter);
  frame.probeRefilter = prefilter->lastTiming();
  auto m = std::make_shared<EnvironmentMaps>();
  for (const Cubemap& mip : probe->specular) m->specular.push_back(mip.faces);
  m->irradiance = probe->irradiance.faces;
  m->dfg = probe->dfg;
  environmentRadiance = meanIrradiance(*m);
  maps = std::move(m);
  scene.environment.source = Environment::Source::Maps;
  scene.environment.maps = maps;
}

float MixedRealityPipeline::Impl::ambientRadiance(const FrameResult& frame) const {
  const Environment& env = scene.environment;
  switch (env.source) {
    case Environment::Source::CameraImage:
      return meanCameraRadiance(frame.conditioned.color, options.render.camera,
                                options.render.exposure.fixedExposure) *
             env.intensity;
    case Environment::Source::Maps:
      return environmentRadiance * env.intensity;
    case Environment::Source::Constant:
      break;
  }
  return env.radiance.mean() * env.intensity;
}

cv::Mat MixedRealityPipeline::Impl::regionMask(cv::Size size, const PlaneDetection& planes) {
  if (input.regions.empty()) return {};
  if (regions.size() != size) {
    regions = cv::Mat::zeros(size, CV_8UC1);
    for (std::size_t r = 0; r < input.regions.size(); ++r) {
      if (input.regions[r].plane) continue;
      const cv::Rect rect = input.regions[r].rect & cv::Rect(0, 0, size.width, size.height);
      regions(rect).setTo(static_cast<int>(r + 1));
    }
  }
  const bool anyPlane = std::any_of(input.regions.begin(), input.regions.end(),
                                    [](const RealRegion& r) { return r.plane.has_value(); });
  if (!anyPlane || planes.labels.size() != size) return regions;
  cv::Mat mask = regions.clone();
  for (std::size_t r = 0; r < input.regions.size(); ++r) {
    if (!input.regions[r].plane) continue;
    const int index = selectPlane(planes, *input.regions[r].plane);
    if (index >= 0) mask.setTo(static_cast<int>(r + 1), largestComponent(planes.labels == index));
  }
  return mask;
}

int selectPlane(const PlaneDetection& detection, const PlaneSelector& selector) {
  const std::vector<Plane>& planes = detection.planes;  // sorted by inliers, largest first
  switch (selector.kind) {
    case PlaneSelector::Kind::Largest:
      return planes.empty() ? -1 : 0;
    case PlaneSelector::Kind::Rank:
      if (selector.rank < 0) throw PreconditionError("selectPlane: rank must be >= 0");
      return selector.rank < static_cast<int>(planes.size()) ? selector.rank : -1;
    case PlaneSelector::Kind::Ground:
      break;
  }
  // Facing up: the normal (towards the camera) within 30 degrees of -y; below the camera by
  // its offset (the camera's signed distance from the plane).
  const double cos30 = std::cos(30.0 * M_PI / 180.0);
  int best = -1;
  for (std::size_t i = 0; i < planes.size(); ++i) {
    if (-planes[i].normal.y() < cos30 || planes[i].offset <= 0.0) continue;
    if (best < 0 || planes[i].offset > planes[best].offset) best = static_cast<int>(i);
  }
  return best;
}

MixedRealityPipeline::MixedRealityPipeline(GlContext& context, const Options& options,
                                           const MixedRealityScene& scene)
    : mImpl(std::make_unique<Impl>(context, options)) {
  mImpl->setScene(scene);
}

MixedRealityPipeline::~MixedRealityPipeline() = default;

void MixedRealityPipeline::setScene(const MixedRealityScene& scene) { mImpl->setScene(scene); }

FrameResult MixedRealityPipeline::process(const RgbdFrame& frame) {
  const PipelineStages& stages = mImpl->options.stages;
  FrameResult result = condition(frame);
  if (stages.normals) computeNormals(result);
  updateEnvironment(result);
  if (stages.lightEstimation) estimateLight(result);
  if (stages.render) render(result);
  return result;
}

FrameResult MixedRealityPipeline::condition(const RgbdFrame& frame) {
  FrameResult result;
  std::optional<RgbdFrame> posed;
  if (mImpl->cameraTracker) posed = mImpl->trackAndFuse(frame, result);
  Stopwatch clock;
  result.conditioned = mImpl->conditioner.process(posed ? *posed : frame);
  result.frameNumber = mImpl->frames++;
  result.cpuMs.conditionMs = clock.elapsedMs();
  return result;
}

void MixedRealityPipeline::computeNormals(FrameResult& frame) {
  Stopwatch clock;
  const ConditionedFrame& c = frame.conditioned;
  frame.normals = mImpl->planeNormals.process(c.depth, c.intrinsics, c.cameraToWorld);
  frame.cpuMs.normalsMs = clock.elapsedMs();
}

void MixedRealityPipeline::updateEnvironment(FrameResult& frame) {
  Impl& p = *mImpl;
  if (!p.environment) return;
  Stopwatch clock;
  const ConditionedFrame& c = frame.conditioned;
  p.environment->add(c.color, c.intrinsics, c.cameraToWorld);
  const auto every = static_cast<std::size_t>(p.options.estimatedEnvironment->refilterEvery);
  if (!p.probe || frame.frameNumber % every == 0) p.refilterProbe(frame);
  frame.cpuMs.environmentMs = clock.elapsedMs();
}

void MixedRealityPipeline::estimateLight(FrameResult& frame) {
  Impl& p = *mImpl;
  if (p.input.estimatedLights.empty()) return;
  requireNormals(frame, "estimateLight");
  if (frame.frameNumber % static_cast<std::size_t>(p.options.lightEstimationEvery) != 0) return;
  Stopwatch clock;
  const ConditionedFrame& c = frame.conditioned;
  const RigidTransform pose = c.cameraToWorld.value_or(RigidTransform::identity());
  const std::optional<LightEstimate> e =
      p.tracker.update(c.color, c.depth, frame.normals->normals, pose.rotation().cast<float>());
  frame.cpuMs.lightEstimationMs = clock.elapsedMs();
  if (!e) return;
  // The fitted ratio of direct to ambient light, anchored to the ambient the renderer uses.
  const float ambient = p.ambientRadiance(frame);
  for (std::size_t i : p.input.estimatedLights) {
    p.scene.lights[i].direction = -e->towardsLight;
    p.scene.lights[i].intensity =
        p.input.scene.lights[i].intensity * e->illuminanceForAmbient(ambient);
  }
  frame.light =
      EstimatedMainLight{*e, ambient, p.scene.lights[p.input.estimatedLights[0]].intensity};
}

void MixedRealityPipeline::render(FrameResult& frame) {
  Impl& p = *mImpl;
  requireNormals(frame, "render");
  const ConditionedFrame& c = frame.conditioned;
  const double scale = p.options.renderScale;
  if (!p.renderer) {
    p.renderer =
        std::make_unique<Renderer>(p.context, c.intrinsics.scaled(scale), p.options.render);
  }
  Stopwatch clock;
  FrameInput input{c.color, c.depth, frame.normals->normals,
                   p.regionMask(c.depth.size(), frame.normals->planes),
                   c.cameraToWorld.value_or(RigidTransform::identity())};
  if (scale != 1.0) input = scaledInput(input, p.renderer->intrinsics());
  frame.render = p.renderer->render(p.scene, input, p.options.aovs);
  frame.cpuMs.renderMs = clock.elapsedMs();
}

const MixedRealityPipeline::Options& MixedRealityPipeline::options() const {
  return mImpl->options;
}

const RenderScene& MixedRealityPipeline::scene() const { return mImpl->scene; }

const std::optional<cv::Rect>& MixedRealityPipeline::crop() const {
  return mImpl->conditioner.crop();
}

const TsdfVolume* MixedRealityPipeline::fusedVolume() const {
  return mImpl->cameraTracker ? &mImpl->cameraTracker->volume() : nullptr;
}

}  // namespace geomr
