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

/// Ground-truth-based ambient occlusion (GTAO, Jimenez et al. 2016) of the ambient and
/// image-based lighting, over the differential G-Buffer (docs/design.md section 7). AO is the
/// cosine-weighted share of the hemisphere in which no geometry lies within `radius`. The
/// differential rule: virtual surfaces take the AO of both worlds; real surfaces take the ratio
/// (AO of both worlds) / (AO of the real geometry alone), like the shadow ratio, because the
/// camera image already shows real geometry occluding real geometry; so a real pixel with no
/// virtual object or manipulation within `radius` keeps the camera colour exactly.
struct AmbientOcclusionOptions {
  bool enabled = true;
  float radius = 0.3f;  ///< metres, world-space search radius around the receiver, (0, 10]
  int directions = 4;   ///< slices through the view vector per pixel, [1, 16]
  int steps = 8;        ///< horizon samples per side of a slice, [1, 32]
  /// Search at half resolution in x and y, then a depth-aware upsample; false: full resolution.
  bool halfResolution = true;
  /// Share of the occlusion applied, [0, 1]: ao' = 1 - intensity (1 - ao), to both terms.
  float intensity = 1.0f;

  /// Throws PreconditionError naming the option unless it is in its range above.
  void validate() const;
};

/// Screen-space reflections (docs/design.md section 7, "Reflections"): the mirror ray of every
/// surface with an image-based specular term (virtual objects, real surfaces with an overridden
/// material) is traced through the G-Buffer of both worlds; where it hits, the lit colour there
/// replaces the environment probe's reflection, faded out towards the image border, long rays,
/// rays towards the camera and rough surfaces.
struct ReflectionOptions {
  bool enabled = true;
  int maxSteps = 96;          ///< ray-march iterations per pixel, 8..1024
  float thickness = 0.1f;     ///< metres a surface is assumed to extend behind its depth, > 0
  float maxDistance = 3.0f;   ///< metres along the ray, > 0
  float maxRoughness = 0.6f;  ///< perceptual roughness above which the probe alone reflects, (0, 1]

  /// Throws PreconditionError on values outside the ranges above.
  void validate() const;
};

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
  AmbientOcclusionOptions ambientOcclusion;
  ReflectionOptions reflections;
  bool fxaa = true;
  /// Profiling: glFinish at every pass boundary, and RenderOutput::wallMs. Slows the frame (the
  /// CPU waits for the GPU between passes); for benchmarks on renderers whose timer queries do
  /// not cover rasterisation (llvmpipe).
  bool profilePasses = false;
  ClipRange clip;

  void validate() const;
};

/// What render() returns. Images are in the output camera's pixel grid.
struct RenderOutput {
  cv::Mat image;          ///< CV_8UC3 RGB, tone-mapped sRGB
  cv::Mat hdr;            ///< CV_32FC3 linear HDR radiance before exposure (aov only)
  cv::Mat virtualMask;    ///< CV_8UC1 255 where a virtual object covers >= half the pixel (aov)
  cv::Mat shadow;         ///< CV_8UC1 shadow factor on real surfaces, 255 = unshadowed (aov;
                          ///< the differential ratio, so it includes the ambient occlusion's)
  cv::Mat normal;         ///< CV_32FC3 G-Buffer normals, camera frame (aov)
  cv::Mat depth;          ///< CV_32FC1 G-Buffer depth, metres (aov)
  cv::Mat albedo;         ///< CV_8UC3 G-Buffer diffuse albedo (aov)
  cv::Mat ao;             ///< CV_32FC1 ambient occlusion applied to the ambient terms, 1 =
                          ///< unoccluded: virtual surfaces both worlds' AO, real surfaces the
                          ///< ratio (above 1 where a manipulation removes real occlusion); aov,
                          ///< empty when RenderOptions::ambientOcclusion is disabled
  float exposure = 1.0f;  ///< the exposure used
  std::vector<std::pair<std::string, double>> gpuMs;  ///< GPU time per pass, milliseconds
  /// With RenderOptions::profilePasses: wall time per pass to glFinish, milliseconds, in order.
  std::vector<std::pair<std::string, double>> wallMs;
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
