#pragma once
// The GL path of the environment methods (docs/design.md sections 9.2 and 9.3), OpenGL 4.5 through
// a headless GlContext (llvmpipe on machines without a GPU). The CPU classes (LookupTexture,
// Stitcher) are the reference; these produce the same cube maps (cubemap.hpp face order and
// orientation) within the tolerances documented in docs/benchmarks.md and checked in
// tests/environment/test_gl_environment.cpp.
//
// Every frame is one draw call into all six faces of a cube-map colour attachment (layered
// rendering: a geometry shader emits each primitive to gl_Layer = face). Results stay on the GPU
// until read back. No GL types here: the GL objects live in src/.

#include <memory>

#include <opencv2/core/mat.hpp>

#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/gl/gl_timing.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr {

class GlContext;

/// Storage of the LUT's texture coordinates on the GPU.
enum class LutFormat {
  Rg16f,  ///< half floats, as the thesis: moves coordinates by up to 1/2048 of the image
  Rg32f,  ///< full precision: the CPU LookupTexture's output
};

/// The lookup-texture method on the GPU: the LUT as a cube map (nearest filtering), the camera
/// image (CV_32FC3 linear radiance) as a float 2D texture with bilinear filtering and
/// clamp-to-edge; each output texel is one LUT fetch and one bilinear image fetch.
class GlLookupTexture {
 public:
  /// Uploads `lut`. Throws geomr::Error when the shaders do not build.
  GlLookupTexture(GlContext& context, const LookupTexture& lut,
                  LutFormat format = LutFormat::Rg16f);
  ~GlLookupTexture();
  GlLookupTexture(const GlLookupTexture&) = delete;
  GlLookupTexture& operator=(const GlLookupTexture&) = delete;

  /// Uploads `image` (CV_32FC3 of imageSize()) and renders the camera-frame cube map on the GPU.
  /// Throws PreconditionError on another size or type.
  void render(const cv::Mat& image);
  /// The last render() as CV_32FC3 faces of faceSize() (reused when `out` fits).
  void readBack(Cubemap& out) const;
  /// render() + readBack().
  void apply(const cv::Mat& image, Cubemap& out);
  Cubemap apply(const cv::Mat& image);

  cv::Size imageSize() const;
  int faceSize() const;
  LutFormat format() const;
  /// Timing of the last render() (upload = the camera image, draw = the six faces).
  const GlTiming& lastTiming() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

/// Stitching on the GPU (thesis 4.5): per frame the camera image is uploaded with its mipmaps
/// (what StitchingOptions::prefilterImage emulates on the CPU; without it, bilinear only), its
/// far-plane quad (stitchingGeometry) is drawn once and a geometry shader emits it to the six
/// faces with each face's 90-degree view-projection from the probe; the fragment shader computes
/// the stitching alpha and fixed-function blending accumulates C = A c + (1 - A) C,
/// alpha = A + (1 - A) alpha into an RGBA32F cube map, as Stitcher does.
class GlStitcher {
 public:
  GlStitcher(GlContext& context, const StitchingOptions& options = {});
  ~GlStitcher();
  GlStitcher(const GlStitcher&) = delete;
  GlStitcher& operator=(const GlStitcher&) = delete;

  /// As Stitcher::add. Throws PreconditionError when the image is not CV_32FC3 of the
  /// intrinsics' size.
  void add(const cv::Mat& image, const CameraIntrinsics& intrinsics,
           const RigidTransform& cameraToWorld);
  /// Forgets every frame (clears the cube map).
  void reset();
  /// Reads the blended colour (premultiplied, CV_32FC3) and coverage (CV_32FC1) back, the
  /// layout of Stitcher::premultiplied() and coverage(); use stitchedRadiance() and
  /// compositeStitched() on them.
  void readBack(Cubemap& premultiplied, Cubemap& coverage) const;
  std::size_t frames() const;
  const StitchingOptions& options() const;
  /// Timing of the last add() (upload = image + mipmaps, draw = the quad into six faces).
  const GlTiming& lastTiming() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
