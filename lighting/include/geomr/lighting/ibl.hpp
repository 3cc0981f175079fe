#pragma once
// Image-based lighting on the CPU (docs/design.md section 8): the split-sum DFG table, the
// GGX-prefiltered specular probe, the diffuse probe (2nd-order spherical harmonics) and box
// parallax correction. This is the reference implementation the GL path is tested against (cf.
// Filament libs/ibl).
//
// BRDF (docs/design.md section 7): GGX D, Schlick F, height-correlated Smith visibility (Lagarde
// and de Rousiers 2014), alpha = perceptual roughness^2. Directions and points are Eigen vectors in
// the world frame (cubemap.hpp) unless stated; radiance is linear RGB, cv::Vec3f like the texels of
// the cube maps it comes from.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/lighting/cubemap.hpp"

namespace geomr {

/// Everything the lighting pass needs from one light probe.
struct PrefilteredEnvironment {
  /// GGX-prefiltered radiance: mip i <-> perceptual roughness i / (n - 1), mip 0 = 256 px (the
  /// environment itself, roughness 0), each mip half the size of the one before.
  std::vector<Cubemap> specular;
  /// Diffuse probe, 128 px: irradiance divided by pi, E(n) / pi, so that a Lambertian surface of
  /// albedo rho reflects rho * irradiance(n) (a constant environment of radiance L gives L).
  Cubemap irradiance;
  /// 128 x 128 CV_32FC3 split-sum table (computeDfg()).
  cv::Mat dfg;
};

// --- BRDF terms (public so tests and the GL port share one definition) -------------------------

/// GGX normal distribution D(h) = a^2 / (pi ((n.h)^2 (a^2 - 1) + 1)^2), 1/sr; a = alpha.
float distributionGgx(float NoH, float alpha);
/// Height-correlated Smith visibility V = G / (4 n.l n.v) (Lagarde and de Rousiers 2014, eq. 99).
float visibilitySmithGgxCorrelated(float NoV, float NoL, float alpha);
/// Burley (Disney 2012) diffuse without the 1/pi: (1 + (F90 - 1)(1 - n.l)^5)(1 + (F90 - 1)(1 -
/// n.v)^5) with F90 = 0.5 + 2 r (l.h)^2, r = perceptual roughness (Burley's "roughness" parameter).
float burleyDiffuseFactor(float NoV, float NoL, float LoH, float perceptualRoughness);
/// Point i of the n-point Hammersley set in [0, 1)^2 (radical inverse base 2).
Eigen::Vector2f hammersley(std::uint32_t i, std::uint32_t n);
/// Smith masking G1(v) of GGX, 2 n.v / (n.v + sqrt(a^2 + (1 - a^2) (n.v)^2)).
float smithG1Ggx(float NoV, float alpha);
/// A GGX normal visible from unit `v` (tangent space, z = normal, v.z > 0) for uniform u in
/// [0, 1)^2 (Heitz 2018): pdf(h) = G1(v) max(0, v.h) D(h) / (n.v).
Eigen::Vector3f sampleVisibleNormalGgx(const Eigen::Vector3f& v, const Eigen::Vector2f& u,
                                       float alpha);
/// GGX half vector in tangent space (z = normal) for uniform u in [0, 1)^2: pdf(h) = D(h) (n.h).
Eigen::Vector3f importanceSampleGgx(const Eigen::Vector2f& u, float alpha);

// --- DFG -----------------------------------------------------------------------------------------

/// The split-sum table (Karis 2013), `size` x `size` CV_32FC3. Texel (column i, row j) is for
/// n.v = (i + 0.5) / size and perceptual roughness r = (j + 0.5) / size (alpha = r^2):
///  - R = A, G = B of E(f0) = f0 * A + B, the directional albedo of the GGX specular lobe with
///    Schlick Fresnel, by importance sampling the GGX visible normals (Heitz 2018; the weights
///    F G2 / G1 stay bounded, so grazing n.v converges like the rest) with `samples` Hammersley
///    points;
///  - B = the Burley diffuse directional albedo (1/pi) integral of burleyDiffuseFactor * n.l over
///    the hemisphere, by cosine importance sampling; multiply with the Lambert irradiance
///    (PrefilteredEnvironment::irradiance) and the albedo.
cv::Mat computeDfg(int size = 128, int samples = 1024);
/// The table entry at n.v and perceptual roughness, bilinear with clamp-to-edge.
cv::Vec3f sampleDfg(const cv::Mat& dfg, float NoV, float perceptualRoughness);

// --- Specular probe -----------------------------------------------------------------------------

struct SpecularOptions {
  int size = 256;    ///< mip 0 face size, texels
  int levels = 7;    ///< mips (256 .. 4 px); level i is for perceptual roughness i / (levels - 1)
  int samples = 32;  ///< GGX samples per texel (thesis default)
  float lodBias = 1.0f;  ///< filtered importance sampling bias (Krivanek and Colbert 2008: +1)
  /// Throws PreconditionError unless size is a power of two >= 2, levels is in
  /// [2, log2(size) + 1] (the last mip at least 1 texel) and samples >= 1.
  void validate() const;
};

/// One sample of a filtered-importance-sampling set (Krivanek and Colbert 2008), in the tangent
/// frame of the texel (z = the texel direction n; the frame is t = normalize((0, 0, 1) x n), or
/// (1, 0, 0) x n when |n.z| >= 0.999, and b = n x t): the estimate is sum w L(l, lod) / sum w.
struct FilterSample {
  Eigen::Vector3f direction;  ///< unit l, tangent space
  float weight;               ///< w
  float lod;                  ///< source mip level, 0.5 log2(omega_s / omega_p) + bias, >= 0
};
/// The GGX set of prefilterSpecularLevel (n = v = r): l reflected about Hammersley GGX half
/// vectors, below-horizon samples dropped, w = n.l, pdf(l) = D / 4; omega_p of a source face of
/// `sourceSize` texels. Shared by the CPU and GL prefilters.
std::vector<FilterSample> ggxFilterSamples(float alpha, int samples, int sourceSize, float lodBias);
/// The cosine set of irradianceImportanceSampled: pdf = n.l / pi, w = 1.
std::vector<FilterSample> cosineFilterSamples(int samples, int sourceSize, float lodBias);
/// The tangent frame of FilterSample around unit n.
void filterTangentFrame(const Eigen::Vector3f& n, Eigen::Vector3f& t, Eigen::Vector3f& b);

/// Box-filtered mip chain of a cube map (face size halves down to 1 texel; size a power of two).
std::vector<Cubemap> buildMipChain(const Cubemap& cube);

/// One specular level: every texel holds the GGX-weighted radiance around its direction
/// (n = v = r, Karis 2013) sum L(l) (n.l) / sum (n.l) over `samples` GGX samples, each fetched from
/// `sourceMips` (buildMipChain of the environment) at the level of filtered importance sampling,
/// lod = 0.5 log2(omega_s / omega_p) + bias. alpha = perceptualRoughness^2; at alpha = 0 the
/// result is the environment resampled to `size`.
Cubemap prefilterSpecularLevel(const std::vector<Cubemap>& sourceMips, float perceptualRoughness,
                               int size, int samples = 32, float lodBias = 1.0f);
/// All levels of SpecularOptions; mip 0 is the environment resampled to `size` (a copy when the
/// sizes match).
std::vector<Cubemap> prefilterSpecular(const Cubemap& environment, const SpecularOptions& o = {});

// --- Diffuse probe ------------------------------------------------------------------------------
// 2nd-order spherical harmonics (Ramamoorthi and Hanrahan 2001), or importance sampling.

/// Nine real SH coefficients per colour channel (bands 0..2) of radiance, in the order
/// Y00, Y1-1, Y10, Y11, Y2-2, Y2-1, Y20, Y21, Y22 over world (x, y, z).
struct SphericalHarmonics {
  std::array<cv::Vec3f, 9> coefficients{};
  /// The real SH basis at unit direction d.
  static std::array<float, 9> basis(const Eigen::Vector3f& d);
  /// Irradiance over pi, E(n) / pi, at unit normal n: sum A_l L_lm Y_lm(n) / pi with
  /// A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4. Negative results (ringing of strong lights) clamp to
  /// 0.
  cv::Vec3f irradiance(const Eigen::Vector3f& n) const;
};

/// Projects a radiance cube map onto SH bands 0..2, weighting every texel by its exact solid angle.
SphericalHarmonics projectSphericalHarmonics(const Cubemap& radiance);
/// The diffuse probe: SphericalHarmonics::irradiance at every texel direction of `size` px faces.
Cubemap irradianceCubemap(const SphericalHarmonics& sh, int size = 128);

/// The diffuse probe by importance sampling (the thesis choice): per texel normal n, `samples`
/// cosine-distributed Hammersley directions fetched from `sourceMips` with filtered importance
/// sampling (pdf = n.l / pi; bias 0 by default: the specular path's +1 flattens the cosine lobe of
/// a linear field by about 4 %); the mean radiance estimates E(n) / pi. Noisier than SH2 at 32
/// samples, but free of ringing around strong lights.
Cubemap irradianceImportanceSampled(const std::vector<Cubemap>& sourceMips, int size = 128,
                                    int samples = 32, float lodBias = 0.0f);

// --- Whole probe ---------------------------------------------------------------------------------

enum class DiffuseMethod {
  SphericalHarmonics,  ///< SH2 projection (default): exact for low frequencies, noise-free
  ImportanceSampled,   ///< irradianceImportanceSampled with diffuseSamples
};

struct PrefilterOptions {
  SpecularOptions specular;
  DiffuseMethod diffuse = DiffuseMethod::SphericalHarmonics;
  int diffuseSamples = 32;   ///< for DiffuseMethod::ImportanceSampled
  int irradianceSize = 128;  ///< diffuse probe face size, texels
  int dfgSize = 128;         ///< 0: leave PrefilteredEnvironment::dfg empty
  int dfgSamples = 1024;
};

/// Prefilters `environment` (linear radiance, CV_32FC3) into a complete probe. The DFG table
/// does not depend on the environment: refilter with refilterEnvironment() to keep it.
PrefilteredEnvironment prefilterEnvironment(const Cubemap& environment,
                                            const PrefilterOptions& options = {});
/// Replaces the specular and diffuse probes of `probe` (environment changed), keeping its DFG.
void refilterEnvironment(PrefilteredEnvironment& probe, const Cubemap& environment,
                         const PrefilterOptions& options = {});

/// Prefiltered specular radiance along `r` at perceptual roughness in [0, 1]: trilinear over
/// the mips (lod = roughness * (levels - 1)), as the shader samples it.
cv::Vec3f sampleSpecular(const PrefilteredEnvironment& probe, const Eigen::Vector3f& r,
                         float perceptualRoughness);

// --- Parallax correction ------------------------------------------------------------------------
// Lagarde and Zanuttini 2012, "Local image-based lighting with parallax-corrected cubemaps".

/// An axis-aligned box proxy of the room around a probe, world frame, metres.
struct BoxProxy {
  Eigen::Vector3f min{-1.0f, -1.0f, -1.0f};
  Eigen::Vector3f max{1.0f, 1.0f, 1.0f};
  Eigen::Vector3f probePosition{0.0f, 0.0f, 0.0f};  ///< where the probe was captured (inside)
};

/// The direction to sample the probe with for a surface point `position` (inside the box) that
/// reflects along `r` (non-zero): r is traced to the box wall it leaves through, and the result is
/// the unit direction from the probe position to that hit point.
Eigen::Vector3f parallaxCorrect(const Eigen::Vector3f& position, const Eigen::Vector3f& r,
                                const BoxProxy& box);

}  // namespace geomr
