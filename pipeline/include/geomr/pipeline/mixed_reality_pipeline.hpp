#pragma once
// The mixed-reality frame pipeline in one object (docs/design.md section 7, frame order): camera
// tracking and TSDF fusion where poses are estimated (section 5), depth conditioning (section 3),
// plane-blended normals (section 4), the environment estimated from the camera (section 9)
// prefiltered into the light probe (section 8), the main light fitted to the RGB-D frame (section
// 7) and the differential renderer (sections 6 and 7), one frame at a time.
//
// It renders into a GL context the caller owns (a window's or the headless one) and keeps no GL
// types in this header.

#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/fusion/camera_tracker.hpp"
#include "geomr/lighting/gl_ibl.hpp"
#include "geomr/lighting/light_estimation.hpp"
#include "geomr/lighting/renderer.hpp"
#include "geomr/normals/plane_blended_normals.hpp"

namespace geomr {

class GlContext;

/// The environment estimated from the camera frames and refiltered into the light probe.
struct EstimatedEnvironmentOptions {
  /// Method, face size (texels per face of the estimate and of the specular mip 0, a power of
  /// two), backend (the GL backend runs in the pipeline's context) and the rest of the estimator.
  EnvironmentOptions estimator;
  /// Frames between refilters of the probe (the first frame always refilters); the estimate
  /// itself takes every frame.
  int refilterEvery = 4;

  void validate() const;  ///< throws PreconditionError
};

/// Which stages process() runs. Conditioning always runs: every other stage reads its output.
struct PipelineStages {
  bool normals = true;  ///< plane-blended normals; light estimation and rendering need them
  /// The main-light fit for the scene's estimated lights (skipped when the scene has none).
  bool lightEstimation = true;
  bool render = true;  ///< the composite and the AOVs
};

/// Options of every stage of MixedRealityPipeline.
struct MixedRealityPipelineOptions {
  PipelineStages stages;
  /// Set: every frame's depth-camera pose is estimated by a CameraTracker (tracked against the
  /// TSDF it fuses the frames into) and replaces the frame's own pose for every later stage; the
  /// first frame's given pose, if any, places the world frame (fusion/camera_tracker.hpp). Set it
  /// for sources without poses or to estimate them anyway. Unset: frames keep the poses they come
  /// with.
  std::optional<CameraTrackerOptions> tracking;
  DepthConditionerOptions conditioning;
  PlaneBlendedNormalsOptions normals;
  RenderOptions render;
  /// The renderer works at this fraction of the conditioned image's size, in (0, 1] (intrinsics
  /// scaled by CameraIntrinsics::scaled(); colour area-averaged, depth, normals and regions
  /// nearest): the composite and AOVs come at that size. Trades resolution for rate.
  double renderScale = 1.0;
  bool aovs = false;  ///< the renderer also reads back the G-Buffer channels, masks and HDR image
  /// The main-light fit. Its camera response (and the estimated environment's) is replaced by
  /// render.camera: the camera image goes through one response.
  LightEstimationOptions lightEstimation;
  /// Frames between fits of the main light (the first frame always fits); in between the
  /// estimated lights keep the last fit.
  int lightEstimationEvery = 1;
  /// Set: the environment is estimated from the camera frames (until the first refilter, the
  /// scene's own environment lights it). Unset: the scene's environment is used as it is.
  std::optional<EstimatedEnvironmentOptions> estimatedEnvironment;

  /// Throws PreconditionError for invalid stage options, for light estimation or rendering
  /// without normals, for an every-N period below 1, or a renderScale outside (0, 1].
  void validate() const;
};

/// Which of a frame's detected planes (PlaneBlendedNormals::Result::planes) a real-material
/// region covers (docs/design.md section 7, "Real-surface materials").
struct PlaneSelector {
  enum class Kind {
    Ground,   ///< of the planes facing up (normal within 30 degrees of the camera's -y, so an
              ///< upright camera), the one farthest below the camera: the floor, else the table
    Largest,  ///< the plane with the most labelled pixels
    Rank,     ///< the plane of rank `rank` by labelled pixels (0 = the largest)
  };
  Kind kind = Kind::Largest;
  int rank = 0;  ///< Rank: >= 0
};

/// Index into `detection.planes` of the plane `selector` picks, or -1 when the frame has none.
int selectPlane(const PlaneDetection& detection, const PlaneSelector& selector);

/// A real-material region: a pixel rectangle of the output (conditioned) image, or in each frame
/// the largest connected part of the pixels labelled with a detected plane (the table top, not
/// a chair rail in the same plane).
struct RealRegion {
  cv::Rect rect;                       ///< pixels of the output image; clipped to it
  std::optional<PlaneSelector> plane;  ///< set: the selected plane's pixels instead of `rect`
  RealMaterial material;
};

/// What is rendered over the frames: the virtual scene, real-material regions, and which lights
/// follow the main light estimated from the frames.
struct MixedRealityScene {
  RenderScene scene;                ///< world frame: the source's pose frame, else the camera frame
  std::vector<RealRegion> regions;  ///< become RenderScene::realMaterials 1.., in order
  /// Indices into scene.lights of the lights fitted per frame (made directional): the direction
  /// of the fit, and the light's own intensity times the fitted illuminance for the ambient level
  /// of the environment in use.
  std::vector<std::size_t> estimatedLights;
};

/// The main light of one frame and what the pipeline made of it.
struct EstimatedMainLight {
  LightEstimate estimate;  ///< the tracker's running estimate; towardsLight in the world frame
  /// The ambient radiance the fit was anchored to (display-linear): the camera image's mean,
  /// the estimated probe's diffuse mean or the constant one, times the environment intensity.
  float ambientRadiance = 0.0f;
  float intensity = 0.0f;  ///< intensity given to the first estimated light
};

/// Wall-clock milliseconds of the stages that ran on this frame (CPU side; GPU passes are in
/// RenderOutput::gpuMs).
struct PipelineTimings {
  /// CameraTracker::track() less its integration: depth filtering, pyramids, the model view
  /// (TSDF ray cast) and the alignment.
  std::optional<double> trackingMs;
  std::optional<double> fusionMs;  ///< the tracker's TSDF integration (TrackingResult::integrateMs)
  std::optional<double> conditionMs;
  std::optional<double> normalsMs;
  /// The estimate's add() and, when refiltered, the probe's refilter and the DFG table.
  std::optional<double> environmentMs;
  std::optional<double> lightEstimationMs;
  std::optional<double> renderMs;  ///< the Renderer::render call (with the region mask)
};

/// The outputs of one frame. Stages that did not run leave their fields empty.
struct FrameResult {
  std::size_t frameNumber = 0;   ///< 0-based count of the frames this pipeline conditioned before
  ConditionedFrame conditioned;  ///< depth, colour, intrinsics and pose in the output pixel grid
  /// With options.tracking: the depth camera's tracked pose and the tracker's health (a lost
  /// frame keeps the last good pose and is not fused).
  std::optional<TrackingResult> tracking;
  /// Plane-blended normals (camera frame), the depth normals and the tracked planes.
  std::optional<PlaneBlendedNormals::Result> normals;
  std::optional<GlTiming> probeRefilter;    ///< set on frames where the probe was refiltered
  std::optional<EstimatedMainLight> light;  ///< set on frames where a fit ran and one exists
  /// The composite (image, tone-mapped sRGB), exposure, per-pass GPU times and, with
  /// options.aovs, the virtual mask, shadow, normal, depth, albedo and HDR images.
  std::optional<RenderOutput> render;
  PipelineTimings cpuMs;
};

/// Runs the stages of MixedRealityPipelineOptions frame after frame. Keeps the state of every
/// stage (the conditioner's crop, tracked planes, the environment estimate and probe, the light
/// tracker, the renderer's GPU state) between frames: one instance per sequence. Not thread-safe;
/// call it on the thread where the GL context is current.
class MixedRealityPipeline {
 public:
  using Options = MixedRealityPipelineOptions;

  /// `context` must outlive the pipeline; the renderer and GL probe filter are made on first use.
  /// Throws PreconditionError for invalid options (Options::validate) or a scene whose estimated
  /// light indices are out of range.
  MixedRealityPipeline(GlContext& context, const Options& options = {},
                       const MixedRealityScene& scene = {});
  ~MixedRealityPipeline();
  MixedRealityPipeline(const MixedRealityPipeline&) = delete;
  MixedRealityPipeline& operator=(const MixedRealityPipeline&) = delete;

  /// Replaces the scene (its estimated lights start from their own values again; an estimated
  /// environment stays). Throws PreconditionError as the constructor does.
  void setScene(const MixedRealityScene& scene);

  /// Runs every enabled stage on one frame: tracking and fusion, condition, normals, environment,
  /// light estimation, render. Throws what the stages throw (InputError for a frame that cannot
  /// be conditioned, FrameError for one the tracker refuses).
  FrameResult process(const RgbdFrame& frame);

  // Stage by stage: process() calls these in this order. Each records its time in
  // FrameResult::cpuMs; environment and light estimation run on the frames their every-N period
  // selects (by FrameResult::frameNumber).

  /// Starts the frame's result: with options.tracking, tracks the frame's depth camera and fuses
  /// the frame, then conditions the frame at the tracked pose (the colour camera's pose follows
  /// through RgbdFrame::depthToColor); without it, conditions the frame as given.
  FrameResult condition(const RgbdFrame& frame);
  /// Plane-blended normals of the conditioned depth.
  void computeNormals(FrameResult& frame);
  /// Adds the frame to the environment estimate and refilters the probe when due (nothing
  /// without options.estimatedEnvironment).
  void updateEnvironment(FrameResult& frame);
  /// Fits the main light when due and applies it to the scene's estimated lights (nothing when
  /// the scene has none). Needs computeNormals (PreconditionError otherwise).
  void estimateLight(FrameResult& frame);
  /// Renders the scene over the frame (at options.renderScale). Needs computeNormals
  /// (PreconditionError otherwise).
  void render(FrameResult& frame);

  const Options& options() const;
  /// The scene as the last frame rendered it: estimated lights and environment applied.
  const RenderScene& scene() const;
  /// The conditioner's crop (set by the first frame when automatic).
  const std::optional<cv::Rect>& crop() const;
  /// The volume the tracker fuses into; nullptr without options.tracking.
  const TsdfVolume* fusedVolume() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
