#pragma once
// Image-based lighting on the GPU (docs/design.md section 8): the GGX-prefiltered specular probe
// (and the importance-sampled diffuse probe) rendered with OpenGL 4.5, layered rendering into every
// mip of a cube map. The CPU functions of ibl.hpp are the reference; both use the same sample sets
// (ggxFilterSamples, cosineFilterSamples), so they differ only in the cube-map filtering (GL's
// seamless bilinear and glGenerateTextureMipmap against sampleCubemap and buildMipChain).
//
// No GL types here: the GL objects live in src/.

#include <memory>
#include <vector>

#include "geomr/gl/gl_timing.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/ibl.hpp"

namespace geomr {

class GlContext;

/// The probe filters of ibl.hpp on the GPU. Keeps its GL objects between calls; every call
/// reads the result back into Cubemaps (CV_32FC3, cubemap.hpp layout).
class GlPrefilter {
 public:
  /// Makes `context` current and builds the shaders. Throws geomr::Error when they do not build.
  explicit GlPrefilter(GlContext& context);
  ~GlPrefilter();
  GlPrefilter(const GlPrefilter&) = delete;
  GlPrefilter& operator=(const GlPrefilter&) = delete;

  /// As prefilterSpecular(): level i for perceptual roughness i / (levels - 1), o.size >> i
  /// texels, GGX filtered importance sampling from the environment's mip chain (level 0 a fetch
  /// at the texel direction from the mip of the output size). `environment`: CV_32FC3, face size
  /// a power of two. Throws PreconditionError on bad options or input.
  std::vector<Cubemap> prefilterSpecular(const Cubemap& environment, const SpecularOptions& o = {});
  /// As irradianceImportanceSampled() on buildMipChain(environment).
  Cubemap irradianceImportanceSampled(const Cubemap& environment, int size = 128, int samples = 32,
                                      float lodBias = 0.0f);
  /// As refilterEnvironment(): the specular levels on the GPU; the diffuse probe on the GPU for
  /// DiffuseMethod::ImportanceSampled, SH2 on the CPU otherwise (counted in lastTiming().cpuMs).
  void refilter(PrefilteredEnvironment& probe, const Cubemap& environment,
                const PrefilterOptions& o = {});

  /// Timing of the last call (gl_timing.hpp; refilter: specular and diffuse together).
  const GlTiming& lastTiming() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
