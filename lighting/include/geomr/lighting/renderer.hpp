#pragma once
// The mixed-reality renderer: shadow maps, differential G-Buffer, deferred PBR lighting, HDR,
// exposure, tone mapping and FXAA over one RGB-D frame (docs/design.md section 7, frame order of
// thesis 4.1).

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/rigid_transform.hpp"
#include "geomr/gbuffer/gbuffer.hpp"
#include "geomr/gbuffer/manipulation.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/light.hpp"

namespace geomr {

class GlContext;

/// A virtual object placed in the world frame.
struct SceneObject {
  std::string name;
  std::shared_ptr<const Mesh> mesh;
  Eigen::Matrix4f objectToWorld = Eigen::Matrix4f::Identity();  ///< metres
  Material material;
  bool castsShadows = true;
};

/// A heightfield placed on a real plane, world frame (Heightfield::centre and ::up in world).
struct Manipulation {
  Heightfield field;
};

/// Everything of the virtual world and the materials of the real one.
struct RenderScene {
  std::vector<SceneObject> objects;
  std::vector<Light> lights;  ///< at most 8, at most 4 with shadows
  /// Materials of real regions: index 0 is the default (every pixel of region 0), others are
  /// selected by FrameInput::regions.
  std::vector<RealMaterial> realMaterials{RealMaterial{}};
  Environment environment;
  std::vector<Manipulation> manipulations;
};

/// One input frame in the output camera's pixel grid (the conditioned frame).
struct FrameInput {
  cv::Mat color;    ///< CV_8UC3 RGB sRGB
  cv::Mat depth;    ///< CV_32FC1 metres, 0 invalid
  cv::Mat normals;  ///< CV_32FC3 unit normals, camera frame ((0,0,0) unknown)
  cv::Mat regions;  ///< optional CV_8UC1 real-material region per pixel
  RigidTransform cameraToWorld;
};

/// Exposure control (docs/design.md section 7: histogram of the previous frame, eye adaptation).
struct ExposureOptions {
  bool automatic = false;
  float fixedExposure = 1.0f;  ///< multiplier on HDR radiance before tone mapping
  /// Automatic: the exposure that maps the luminance at `percentile` of the log-luminance
  /// histogram of the previous frame's virtual pixels to `target` (display-linear). Real pixels
  /// are the camera image seen through the same exposure and carry no information about it.
  float percentile = 0.5f;
  float target = 0.18f;
  float adaptationRate = 0.3f;  ///< share of the change applied per frame (0..1]
  float minExposure = 0.125f, maxExposure = 8.0f;

  /// Throws PreconditionError unless fixedExposure > 0, 0 < percentile < 1, target > 0,
  /// 0 < adaptationRate <= 1 and 0 < minExposure <= maxExposure.
  void validate() const;
};

/// The log2-luminance histogram of adaptExposure: kExposureHistogramBins bins of equal width
/// over [kExposureHistogramMinEv, kExposureHistogramMaxEv) EV (log2 of linear luminance).
constexpr int kExposureHistogramBins = 64;
constexpr float kExposureHistogramMinEv = -12.0f, kExposureHistogramMaxEv = 6.0f;

/// Eye adaptation of ExposureOptions::automatic (docs/design.md section 7), a pure function: the
/// exposure of the next frame from `luminance`, the linear Rec. 709 luminance (luminance709) of
/// samples of this frame's virtual pixels before exposure, and the exposure E of this frame.
/// Samples > 0 go into the histogram above (clamped into its end bins); L is the centre of the
/// first bin whose cumulative count exceeds floor(percentile x samples), E* = clamp(target / L,
/// minExposure, maxExposure) the exposure that maps L to the target, and the exposure moves the
/// share a = adaptationRate of the way there in log2: log2 E' = (1 - a) log2 E + a log2 E*. So
/// over n frames of one view log2 E_n - log2 E* = (1 - a)^n (log2 E_0 - log2 E*). Without a
/// sample > 0, E' = E. Throws PreconditionError on invalid options or E <= 0.
float adaptExposure(const std::vector<float>& luminance, float previousExposure,
                    const ExposureOptions& options);

struct RenderOptions {
  int shadowMapSize = 2048;    ///< texels per side
  int pcfRadius = 1;           ///< PCF kernel (2 r + 1)^2 bilinear taps; 0 = hard shadows
  float shadowBias = 0.0005f;  ///< window depth
  int realShadowGridStep = 2;  ///< pixels per cell of the real-geometry caster mesh
  float softEdge = 0.01f;      ///< metres (occlusion edge, ARCore)
  bool burleyDiffuse = true;   ///< false: Lambert
  /// The camera's response: linearises the camera image, and its forward maps the HDR composite
  /// to display values, so an untouched real pixel keeps the camera's value at any exposure
  /// (docs/design.md section 7, "Camera response").
  CameraResponse camera;
  /// The display exposure, fixed or automatic. The camera image's radiance is divided by it
  /// before lighting and multiplied again before the response, so it changes virtual pixels only.
  ExposureOptions exposure;
  bool fxaa = true;
  ClipRange clip;

  void validate() const;
};

/// What render() returns. Images are in the output camera's pixel grid.
struct RenderOutput {
  cv::Mat image;          ///< CV_8UC3 RGB, tone-mapped sRGB
  cv::Mat hdr;            ///< CV_32FC3 linear HDR radiance before exposure (aov only)
  cv::Mat virtualMask;    ///< CV_8UC1 255 where a virtual object covers >= half the pixel (aov)
  cv::Mat shadow;         ///< CV_8UC1 shadow factor on real surfaces, 255 = unshadowed (aov)
  cv::Mat normal;         ///< CV_32FC3 G-Buffer normals, camera frame (aov)
  cv::Mat depth;          ///< CV_32FC1 G-Buffer depth, metres (aov)
  cv::Mat albedo;         ///< CV_8UC3 G-Buffer diffuse albedo (aov)
  float exposure = 1.0f;  ///< the exposure used
  std::vector<std::pair<std::string, double>> gpuMs;  ///< GPU time per pass, milliseconds
};

/// Renders frames of one camera. Keeps GPU state (G-Buffer, shadow maps, meshes, the exposure
/// of the previous frame) between frames.
class Renderer {
 public:
  /// `k`: intrinsics of the frames to render (no distortion). Throws PreconditionError on bad
  /// options; geomr::Error when shaders fail to build.
  Renderer(GlContext& context, const CameraIntrinsics& k, const RenderOptions& options = {});
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  /// Renders one frame. `aovs` also reads back the G-Buffer channels, masks and HDR image.
  /// Throws PreconditionError when the frame does not match the intrinsics or the scene has
  /// too many lights.
  RenderOutput render(const RenderScene& scene, const FrameInput& frame, bool aovs = false);

  const CameraIntrinsics& intrinsics() const;
  /// The G-Buffer of the last frame.
  const GBuffer& gbuffer() const;

 private:
  int width() const;
  int height() const;
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
