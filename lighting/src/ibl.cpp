#include "geomr/lighting/ibl.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

constexpr float kPi = 3.14159265358979323846f;

bool isPowerOfTwo(int n) { return n > 0 && (n & (n - 1)) == 0; }

/// Trilinear fetch of a mip chain at fractional level `lod` (clamped to the chain).
cv::Vec3f sampleMips(const std::vector<Cubemap>& mips, const Eigen::Vector3f& d, float lod) {
  lod = std::clamp(lod, 0.0f, static_cast<float>(mips.size() - 1));
  const int l0 = static_cast<int>(lod);
  const float f = lod - l0;
  const cv::Vec3f a = sampleCubemap(mips[l0], d);
  if (f <= 0.0f || l0 + 1 >= static_cast<int>(mips.size())) return a;
  return a * (1.0f - f) + sampleCubemap(mips[l0 + 1], d) * f;
}

/// Same size as `cube`, resampled to `size` (bilinear, or a copy when sizes match).
Cubemap resampleCube(const std::vector<Cubemap>& mips, int size) {
  for (const Cubemap& m : mips) {
    if (m.size() == size) return m.clone();
  }
  Cubemap out = Cubemap::create(size);
  // Pick the mip just finer than the target so bilinear does not alias.
  std::size_t level = 0;
  while (level + 1 < mips.size() && mips[level + 1].size() >= size) ++level;
  cv::parallel_for_(cv::Range(0, 6 * size), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / size, y = row % size;
      cv::Vec3f* dst = out.faces[f].ptr<cv::Vec3f>(y);
      for (int x = 0; x < size; ++x) {
        dst[x] =
            sampleCubemap(mips[level], cubeFaceDirection(f, (x + 0.5f) / size, (y + 0.5f) / size));
      }
    }
  });
  return out;
}

}  // namespace

float distributionGgx(float NoH, float alpha) {
  const float a2 = alpha * alpha;
  const float d = NoH * NoH * (a2 - 1.0f) + 1.0f;
  return a2 / (kPi * d * d);
}

float visibilitySmithGgxCorrelated(float NoV, float NoL, float alpha) {
  const float a2 = alpha * alpha;
  const float ggxl = NoV * std::sqrt((NoL - NoL * a2) * NoL + a2);
  const float ggxv = NoL * std::sqrt((NoV - NoV * a2) * NoV + a2);
  return 0.5f / (ggxv + ggxl);
}

float burleyDiffuseFactor(float NoV, float NoL, float LoH, float r) {
  const float f90 = 0.5f + 2.0f * r * LoH * LoH;
  const float l = 1.0f + (f90 - 1.0f) * std::pow(1.0f - NoL, 5.0f);
  const float v = 1.0f + (f90 - 1.0f) * std::pow(1.0f - NoV, 5.0f);
  return l * v;
}

Eigen::Vector2f hammersley(std::uint32_t i, std::uint32_t n) {
  std::uint32_t bits = i;
  bits = (bits << 16u) | (bits >> 16u);
  bits = ((bits & 0x55555555u) << 1u) | ((bits & 0xAAAAAAAAu) >> 1u);
  bits = ((bits & 0x33333333u) << 2u) | ((bits & 0xCCCCCCCCu) >> 2u);
  bits = ((bits & 0x0F0F0F0Fu) << 4u) | ((bits & 0xF0F0F0F0u) >> 4u);
  bits = ((bits & 0x00FF00FFu) << 8u) | ((bits & 0xFF00FF00u) >> 8u);
  return {static_cast<float>(i) / n, static_cast<float>(bits * 2.3283064365386963e-10)};
}

Eigen::Vector3f importanceSampleGgx(const Eigen::Vector2f& u, float alpha) {
  const float a2 = alpha * alpha;
  const float phi = 2.0f * kPi * u[0];
  const float cosTheta = std::sqrt((1.0f - u[1]) / (1.0f + (a2 - 1.0f) * u[1]));
  const float sinTheta = std::sqrt(std::max(0.0f, 1.0f - cosTheta * cosTheta));
  return {sinTheta * std::cos(phi), sinTheta * std::sin(phi), cosTheta};
}

float smithG1Ggx(float NoV, float alpha) {
  const float a2 = alpha * alpha;
  return 2.0f * NoV / (NoV + std::sqrt(a2 + (1.0f - a2) * NoV * NoV));
}

Eigen::Vector3f sampleVisibleNormalGgx(const Eigen::Vector3f& v, const Eigen::Vector2f& u,
                                       float alpha) {
  // Heitz 2018, "Sampling the GGX distribution of visible normals", listing 1 (isotropic).
  const Eigen::Vector3f vh = Eigen::Vector3f(alpha * v[0], alpha * v[1], v[2]).normalized();
  const float lensq = vh[0] * vh[0] + vh[1] * vh[1];
  Eigen::Vector3f t1 = Eigen::Vector3f::UnitX();
  if (lensq > 0.0f) t1 = Eigen::Vector3f(-vh[1], vh[0], 0.0f) / std::sqrt(lensq);
  const Eigen::Vector3f t2 = vh.cross(t1);
  const float r = std::sqrt(u[0]), phi = 2.0f * kPi * u[1];
  const float p1 = r * std::cos(phi);
  const float s = 0.5f * (1.0f + vh[2]);
  const float p2 = (1.0f - s) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + s * r * std::sin(phi);
  const Eigen::Vector3f nh =
      p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2)) * vh;
  return Eigen::Vector3f(alpha * nh[0], alpha * nh[1], std::max(0.0f, nh[2])).normalized();
}

cv::Mat computeDfg(int size, int samples) {
  if (size < 1 || samples < 1) throw PreconditionError("computeDfg: size and samples must be >= 1");
  cv::Mat dfg(size, size, CV_32FC3);
  cv::parallel_for_(cv::Range(0, size), [&](const cv::Range& rows) {
    for (int j = rows.start; j < rows.end; ++j) {
      const float r = (j + 0.5f) / size;
      const float alpha = r * r;
      for (int i = 0; i < size; ++i) {
        const float NoV = (i + 0.5f) / size;
        const Eigen::Vector3f v(std::sqrt(1.0f - NoV * NoV), 0.0f, NoV);
        double a = 0.0, b = 0.0, d = 0.0;
        for (int k = 0; k < samples; ++k) {
          const Eigen::Vector2f u = hammersley(k, samples);
          // Specular: visible normals (Heitz 2018), pdf(l) = G1(v) D (v.h) / (4 (n.v) (v.h)), so
          // f (n.l) / pdf = F G2 / G1(v): bounded weights, also at grazing n.v.
          const Eigen::Vector3f h = sampleVisibleNormalGgx(v, u, alpha);
          const float VoH = v.dot(h);
          const Eigen::Vector3f l = 2.0f * VoH * h - v;
          const float NoL = l[2];
          if (NoL > 0.0f && VoH > 0.0f) {
            const float g2 = visibilitySmithGgxCorrelated(NoV, NoL, alpha) * 4.0f * NoL * NoV;
            const float g = g2 / smithG1Ggx(NoV, alpha);
            const float fc = std::pow(1.0f - VoH, 5.0f);
            a += (1.0f - fc) * g;
            b += fc * g;
          }
          // Diffuse: cosine sampling, pdf = n.l / pi, so (factor / pi) (n.l) / pdf = factor.
          const float sinT = std::sqrt(u[0]), phi = 2.0f * kPi * u[1];
          const Eigen::Vector3f ld(sinT * std::cos(phi), sinT * std::sin(phi),
                                   std::sqrt(1.0f - u[0]));
          const Eigen::Vector3f hd = (ld + v).normalized();
          d += burleyDiffuseFactor(NoV, ld[2], ld.dot(hd), r);
        }
        dfg.at<cv::Vec3f>(j, i) =
            cv::Vec3f(static_cast<float>(a / samples), static_cast<float>(b / samples),
                      static_cast<float>(d / samples));
      }
    }
  });
  return dfg;
}

cv::Vec3f sampleDfg(const cv::Mat& dfg, float NoV, float r) {
  const int n = dfg.cols;
  const float fx = std::clamp(NoV * n - 0.5f, 0.0f, n - 1.0f);
  const float fy = std::clamp(r * dfg.rows - 0.5f, 0.0f, dfg.rows - 1.0f);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, n - 1), y1 = std::min(y0 + 1, dfg.rows - 1);
  const float wx = fx - x0, wy = fy - y0;
  return (1 - wx) * (1 - wy) * dfg.at<cv::Vec3f>(y0, x0) +
         wx * (1 - wy) * dfg.at<cv::Vec3f>(y0, x1) + (1 - wx) * wy * dfg.at<cv::Vec3f>(y1, x0) +
         wx * wy * dfg.at<cv::Vec3f>(y1, x1);
}

void SpecularOptions::validate() const {
  if (size < 2 || !isPowerOfTwo(size)) {
    throw PreconditionError("SpecularOptions: size " + std::to_string(size) +
                            " must be a power of two >= 2");
  }
  int log2Size = 0;
  for (int s = size; s > 1; s >>= 1) ++log2Size;
  // Mip i is size >> i texels: the last of log2(size) + 1 levels is 1 texel (and no shift of
  // the size by levels - 1 may exceed its bits).
  if (levels < 2 || levels > log2Size + 1) {
    throw PreconditionError(
        "SpecularOptions: levels " + std::to_string(levels) +
        " out of range (expected 2 to log2(size) + 1 = " + std::to_string(log2Size + 1) +
        " for size " + std::to_string(size) + ")");
  }
  if (samples < 1) throw PreconditionError("SpecularOptions: samples < 1");
}

void filterTangentFrame(const Eigen::Vector3f& n, Eigen::Vector3f& t, Eigen::Vector3f& b) {
  const Eigen::Vector3f up =
      std::abs(n[2]) < 0.999f ? Eigen::Vector3f::UnitZ() : Eigen::Vector3f::UnitX();
  t = up.cross(n).normalized();
  b = n.cross(t);
}

namespace {

/// Every texel of a `size` cube map: the weighted mean over `set` (tangent-space directions in
/// the texel's frame, filterTangentFrame) of the mips sampled at each sample's level. The CPU
/// half of the GGX and cosine prefilters (the GL half is lighting/shaders/prefilter.frag).
Cubemap filterWithSamples(const std::vector<Cubemap>& mips, const std::vector<FilterSample>& set,
                          int size) {
  float total = 0.0f;
  for (const FilterSample& s : set) total += s.weight;
  Cubemap out = Cubemap::create(size);
  cv::parallel_for_(cv::Range(0, 6 * size), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / size, y = row % size;
      cv::Vec3f* dst = out.faces[f].ptr<cv::Vec3f>(y);
      for (int x = 0; x < size; ++x) {
        const Eigen::Vector3f n = cubeTexelDirection(f, x, y, size);
        Eigen::Vector3f t, b;
        filterTangentFrame(n, t, b);
        cv::Vec3f sum(0, 0, 0);
        for (const FilterSample& s : set) {
          const Eigen::Vector3f& l = s.direction;
          sum += sampleMips(mips, t * l[0] + b * l[1] + n * l[2], s.lod) * s.weight;
        }
        dst[x] = sum / total;
      }
    }
  });
  return out;
}

}  // namespace

std::vector<FilterSample> ggxFilterSamples(float alpha, int samples, int sourceSize,
                                           float lodBias) {
  std::vector<FilterSample> set;
  const float w0 = static_cast<float>(sourceSize);
  const float omegaP = 4.0f * kPi / (6.0f * w0 * w0);
  for (int k = 0; k < samples; ++k) {
    const Eigen::Vector3f h = importanceSampleGgx(hammersley(k, samples), alpha);
    const Eigen::Vector3f l(2.0f * h[2] * h[0], 2.0f * h[2] * h[1], 2.0f * h[2] * h[2] - 1.0f);
    if (l[2] <= 0.0f) continue;
    const float pdf = distributionGgx(h[2], alpha) / 4.0f;  // D (n.h) / (4 v.h), n.h = v.h
    const float omegaS = 1.0f / (samples * pdf);
    set.push_back({l, l[2], std::max(0.0f, 0.5f * std::log2(omegaS / omegaP) + lodBias)});
  }
  return set;
}

std::vector<FilterSample> cosineFilterSamples(int samples, int sourceSize, float lodBias) {
  std::vector<FilterSample> set;
  const float w0 = static_cast<float>(sourceSize);
  const float omegaP = 4.0f * kPi / (6.0f * w0 * w0);
  for (int k = 0; k < samples; ++k) {
    const Eigen::Vector2f u = hammersley(k, samples);
    const float sinT = std::sqrt(u[0]), phi = 2.0f * kPi * u[1];
    const Eigen::Vector3f l(sinT * std::cos(phi), sinT * std::sin(phi), std::sqrt(1.0f - u[0]));
    const float pdf = std::max(l[2], 1e-4f) / kPi;  // cosine distribution
    set.push_back(
        {l, 1.0f, std::max(0.0f, 0.5f * std::log2(1.0f / (samples * pdf) / omegaP) + lodBias)});
  }
  return set;
}

std::vector<Cubemap> buildMipChain(const Cubemap& cube) {
  cube.validate("buildMipChain");
  if (!isPowerOfTwo(cube.size())) {
    throw PreconditionError("buildMipChain: face size " + std::to_string(cube.size()) +
                            " is not a power of two");
  }
  std::vector<Cubemap> mips{cube};
  while (mips.back().size() > 1) {
    Cubemap next;
    for (int f = 0; f < 6; ++f) {
      cv::resize(mips.back().faces[f], next.faces[f], cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    }
    mips.push_back(std::move(next));
  }
  return mips;
}

Cubemap prefilterSpecularLevel(const std::vector<Cubemap>& mips, float roughness, int size,
                               int samples, float lodBias) {
  if (mips.empty()) throw PreconditionError("prefilterSpecularLevel: no source mips");
  const float alpha = roughness * roughness;
  if (alpha <= 0.0f) return resampleCube(mips, size);

  // With n = v = r every texel sees the same samples in its own tangent frame: precompute the
  // local directions, weights and mip levels once (Karis 2013; Krivanek and Colbert 2008).
  const std::vector<FilterSample> set = ggxFilterSamples(alpha, samples, mips[0].size(), lodBias);
  return filterWithSamples(mips, set, size);
}

std::vector<Cubemap> prefilterSpecular(const Cubemap& environment, const SpecularOptions& o) {
  o.validate();
  const std::vector<Cubemap> mips = buildMipChain(environment);
  std::vector<Cubemap> levels;
  for (int i = 0; i < o.levels; ++i) {
    const float r = static_cast<float>(i) / (o.levels - 1);
    levels.push_back(prefilterSpecularLevel(mips, r, o.size >> i, o.samples, o.lodBias));
  }
  return levels;
}

std::array<float, 9> SphericalHarmonics::basis(const Eigen::Vector3f& d) {
  const float x = d[0], y = d[1], z = d[2];
  return {0.282095f,
          0.488603f * y,
          0.488603f * z,
          0.488603f * x,
          1.092548f * x * y,
          1.092548f * y * z,
          0.315392f * (3.0f * z * z - 1.0f),
          1.092548f * x * z,
          0.546274f * (x * x - y * y)};
}

cv::Vec3f SphericalHarmonics::irradiance(const Eigen::Vector3f& n) const {
  // A_l / pi: 1, 2/3, 1/4 (Ramamoorthi and Hanrahan 2001).
  static const float kBand[9] = {1.0f,  2.0f / 3, 2.0f / 3, 2.0f / 3, 0.25f,
                                 0.25f, 0.25f,    0.25f,    0.25f};
  const auto y = basis(n);
  cv::Vec3f e(0, 0, 0);
  for (int i = 0; i < 9; ++i) e += coefficients[i] * (kBand[i] * y[i]);
  for (int c = 0; c < 3; ++c) e[c] = std::max(0.0f, e[c]);
  return e;
}

SphericalHarmonics projectSphericalHarmonics(const Cubemap& radiance) {
  radiance.validate("projectSphericalHarmonics");
  const int n = radiance.size();
  std::vector<std::array<cv::Vec3d, 9>> rows(6 * n);
  cv::parallel_for_(cv::Range(0, 6 * n), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / n, y = row % n;
      std::array<cv::Vec3d, 9> acc{};
      const cv::Vec3f* src = radiance.faces[f].ptr<cv::Vec3f>(y);
      for (int x = 0; x < n; ++x) {
        const auto b = SphericalHarmonics::basis(cubeTexelDirection(f, x, y, n));
        const double w = cubeTexelSolidAngle(x, y, n);
        const cv::Vec3d l(src[x][0], src[x][1], src[x][2]);
        for (int i = 0; i < 9; ++i) acc[i] += l * (w * b[i]);
      }
      rows[row] = acc;
    }
  });
  SphericalHarmonics sh;
  std::array<cv::Vec3d, 9> total{};
  for (const auto& r : rows)
    for (int i = 0; i < 9; ++i) total[i] += r[i];
  for (int i = 0; i < 9; ++i) sh.coefficients[i] = cv::Vec3f(total[i]);
  return sh;
}

Cubemap irradianceCubemap(const SphericalHarmonics& sh, int size) {
  Cubemap out = Cubemap::create(size);
  cv::parallel_for_(cv::Range(0, 6 * size), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / size, y = row % size;
      cv::Vec3f* dst = out.faces[f].ptr<cv::Vec3f>(y);
      for (int x = 0; x < size; ++x) dst[x] = sh.irradiance(cubeTexelDirection(f, x, y, size));
    }
  });
  return out;
}

Cubemap irradianceImportanceSampled(const std::vector<Cubemap>& mips, int size, int samples,
                                    float lodBias) {
  if (mips.empty() || size < 1 || samples < 1) {
    throw PreconditionError("irradianceImportanceSampled: no mips, size or samples < 1");
  }
  const std::vector<FilterSample> set = cosineFilterSamples(samples, mips[0].size(), lodBias);
  return filterWithSamples(mips, set, size);
}

void refilterEnvironment(PrefilteredEnvironment& probe, const Cubemap& environment,
                         const PrefilterOptions& o) {
  environment.validate("refilterEnvironment");
  requireImage(environment.faces[0], CV_32FC3, "refilterEnvironment", "the environment's faces");
  probe.specular = prefilterSpecular(environment, o.specular);
  if (o.diffuse == DiffuseMethod::ImportanceSampled) {
    probe.irradiance =
        irradianceImportanceSampled(buildMipChain(environment), o.irradianceSize, o.diffuseSamples);
  } else {
    probe.irradiance = irradianceCubemap(projectSphericalHarmonics(environment), o.irradianceSize);
  }
}

PrefilteredEnvironment prefilterEnvironment(const Cubemap& environment, const PrefilterOptions& o) {
  PrefilteredEnvironment probe;
  refilterEnvironment(probe, environment, o);
  if (o.dfgSize > 0) probe.dfg = computeDfg(o.dfgSize, o.dfgSamples);
  return probe;
}

cv::Vec3f sampleSpecular(const PrefilteredEnvironment& probe, const Eigen::Vector3f& r,
                         float roughness) {
  if (probe.specular.empty()) throw PreconditionError("sampleSpecular: probe has no specular mips");
  const float lod = std::clamp(roughness, 0.0f, 1.0f) * (probe.specular.size() - 1);
  return sampleMips(probe.specular, r, lod);
}

Eigen::Vector3f parallaxCorrect(const Eigen::Vector3f& p, const Eigen::Vector3f& r,
                                const BoxProxy& box) {
  // Distance along r to the wall the ray leaves through: the nearest of the far slab planes.
  float t = std::numeric_limits<float>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (r[i] > 0.0f) t = std::min(t, (box.max[i] - p[i]) / r[i]);
    if (r[i] < 0.0f) t = std::min(t, (box.min[i] - p[i]) / r[i]);
  }
  if (!std::isfinite(t)) throw PreconditionError("parallaxCorrect: zero reflection vector");
  return (p + t * r - box.probePosition).normalized();
}

}  // namespace geomr
