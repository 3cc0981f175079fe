// Cube maps, the DFG table, prefiltering and parallax correction against analytic answers.

#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "cubemap_test_support.hpp"
#include "geomr/core/error.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/ibl.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3f unit(float x, float y, float z) { return Eigen::Vector3f(x, y, z).normalized(); }

using test::cubeOf;

TEST(Cubemap, FaceTableIsOpenGls) {
  // OpenGL 4.6 table 8.19 at the corner s = t = 0 of each face, and the face centres.
  const int n = 64;
  EXPECT_LT((cubeFaceDirection(kPosX, 0, 0) - Eigen::Vector3f(1, 1, 1)).norm(), 1e-6);
  EXPECT_LT((cubeFaceDirection(kNegX, 0, 0) - Eigen::Vector3f(-1, 1, -1)).norm(), 1e-6);
  EXPECT_LT((cubeFaceDirection(kPosY, 0, 0) - Eigen::Vector3f(-1, 1, -1)).norm(), 1e-6);
  EXPECT_LT((cubeFaceDirection(kNegY, 0, 0) - Eigen::Vector3f(-1, -1, 1)).norm(), 1e-6);
  EXPECT_LT((cubeFaceDirection(kPosZ, 0, 0) - Eigen::Vector3f(-1, 1, 1)).norm(), 1e-6);
  EXPECT_LT((cubeFaceDirection(kNegZ, 0, 0) - Eigen::Vector3f(1, 1, -1)).norm(), 1e-6);
  const Eigen::Vector3f axes[6] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                   {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  for (int f = 0; f < 6; ++f) {
    EXPECT_LT((cubeFaceDirection(f, 0.5f, 0.5f) - axes[f]).norm(), 1e-6) << "face " << f;
  }
  // Every texel centre maps back to itself.
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; y += 7)
      for (int x = 0; x < n; x += 5) {
        int f2, x2, y2;
        cubeNearestTexel(cubeTexelDirection(f, x, y, n), n, f2, x2, y2);
        EXPECT_EQ(f2, f);
        EXPECT_EQ(x2, x);
        EXPECT_EQ(y2, y);
      }
}

TEST(Cubemap, TexelSolidAnglesSumToFourPi) {
  for (int n : {1, 7, 64}) {
    double sum = 0;
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) sum += 6.0 * cubeTexelSolidAngle(x, y, n);
    EXPECT_NEAR(sum, 4.0 * kPi, 1e-9) << "size " << n;
  }
}

TEST(Equirect, DirectionFollowsSpecSection1) {
  const int w = 512, h = 256;
  // Centre column looks along +Z; top row up (-Y); u = W/4 - 0.5 is phi = -pi/2, i.e. -X.
  EXPECT_LT((equirectDirection(w / 2 - 0.5, h / 2 - 0.5, w, h) - Eigen::Vector3f(0, 0, 1)).norm(),
            1e-6);
  EXPECT_LT((equirectDirection(w / 2 - 0.5, -0.5, w, h) - Eigen::Vector3f(0, -1, 0)).norm(), 1e-6);
  EXPECT_LT((equirectDirection(w / 4 - 0.5, h / 2 - 0.5, w, h) - Eigen::Vector3f(-1, 0, 0)).norm(),
            1e-6);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ur(0, w - 1), vr(0, h - 1);
  for (int i = 0; i < 100; ++i) {
    const double u = ur(rng), v = vr(rng);
    double u2, v2;
    equirectCoords(equirectDirection(u, v, w, h), w, h, u2, v2);
    EXPECT_NEAR(u2, u, 1e-3);
    EXPECT_NEAR(v2, v, 1e-3);
  }
}

// Issue 20 A.1: a NaN direction or pixel coordinate used to become a NaN texel index and a wild
// read. Both lookups now refuse it, and coordinates far outside a panorama read its edge rows.
TEST(Cubemap, NonFiniteLookupsAreRefused) {
  int face = 0;
  float s = 0.0f, t = 0.0f;
  const float nan = std::nanf("");
  EXPECT_THROW(cubeFaceCoords({nan, 0.0f, 1.0f}, face, s, t), PreconditionError);
  EXPECT_THROW(cubeFaceCoords({0.0f, 0.0f, 0.0f}, face, s, t), PreconditionError);
  EXPECT_THROW(cubeFaceCoords({INFINITY, 0.0f, 1.0f}, face, s, t), PreconditionError);
  cv::Mat pano(8, 16, CV_32FC3);
  for (int y = 0; y < 8; ++y) pano.row(y).setTo(cv::Scalar(y, y, y));
  EXPECT_THROW(sampleEquirect(pano, std::nan(""), 2.0), PreconditionError);
  EXPECT_THROW(sampleEquirect(pano, 3.0, INFINITY), PreconditionError);
  // Rows are constant, so far above (below) the panorama the sample is the top (bottom) row.
  EXPECT_FLOAT_EQ(sampleEquirect(pano, 1e12, -1e9)[0], 0.0f);
  EXPECT_FLOAT_EQ(sampleEquirect(pano, -1e12, 1e9)[0], 7.0f);
}

TEST(Cubemap, BilinearIsSeamCorrect) {
  // A smooth field with a large gradient: clamp-to-edge sampling errs by half a texel times the
  // gradient at every face edge (about 0.1 here); seam-correct bilinear errs by O(texel^2) only.
  const int n = 64;
  auto f = [](const Eigen::Vector3f& d) { return cv::Vec3f(10 * d[0], 10 * d[1] + 5 * d[2], 1); };
  const Cubemap cube = cubeOf(n, f);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1), e(1.0f - 1.5f / n, 1.0f);
  double worstEdge = 0, worstInterior = 0;
  for (int i = 0; i < 20000; ++i) {
    Eigen::Vector3f d(u(rng), u(rng), u(rng));
    const bool edge = i % 2 == 0;
    if (edge) {  // within 1.5 texels of an edge or a corner of some face
      const int a = i % 3, b = (a + 1) % 3;
      d[a] = std::copysign(1.0f, d[a]);
      d[b] = std::copysign(e(rng), d[b]);
      if (i % 10 == 0) d[(a + 2) % 3] = std::copysign(e(rng), d[(a + 2) % 3]);
    }
    const double err = cv::norm(sampleCubemap(cube, d) - f(d.normalized()));
    (edge ? worstEdge : worstInterior) = std::max(edge ? worstEdge : worstInterior, err);
  }
  EXPECT_LT(worstInterior, 0.02);
  EXPECT_LT(worstEdge, 0.03);
}

TEST(Cubemap, EquirectRoundTripAndFaceOrientation) {
  // Upper hemisphere (towards -Y) blue, lower red: the +Y face (down) must be red, -Y blue.
  const int w = 256, h = 128;
  cv::Mat pano(h, w, CV_32FC3);
  for (int v = 0; v < h; ++v)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3f d = equirectDirection(x, v, w, h);
      pano.at<cv::Vec3f>(v, x) = cv::Vec3f(1 + d[1], 1 - d[1], 0.5f + 0.25f * d[0] + 0.25f * d[2]);
    }
  const Cubemap cube = equirectToCubemap(pano, 64);
  EXPECT_GT(cube.faces[kPosY].at<cv::Vec3f>(32, 32)[0], 1.9f);  // red = 1 + y
  EXPECT_GT(cube.faces[kNegY].at<cv::Vec3f>(32, 32)[1], 1.9f);
  const cv::Mat back = cubemapToEquirect(cube, w);
  cv::Mat diff = cv::abs(back - pano);
  double worst;
  cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
  EXPECT_LT(worst, 0.01);
}

TEST(Orientation, MarkerLandsAtItsPixelAndOnTheMirrorSphere) {
  const int w = 256, h = 128;
  const int mu = 40, mv = 30;  // marker pixel: upper left quarter, i.e. towards -X, up (-Y)
  cv::Mat pano(h, w, CV_32FC3, cv::Scalar::all(0.1));
  const Eigen::Vector3f m = equirectDirection(mu, mv, w, h);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      if (equirectDirection(u, v, w, h).dot(m) > std::cos(0.06))
        pano.at<cv::Vec3f>(v, u) = {50, 0, 0};
  ASSERT_LT(m[0], 0);
  ASSERT_LT(m[1], 0);
  const Cubemap cube = equirectToCubemap(pano, 64, 2);
  const cv::Mat out = cubemapToEquirect(cube, w);
  cv::Point peak;
  cv::Mat red;
  cv::extractChannel(out, red, 0);
  cv::minMaxLoc(red, nullptr, nullptr, nullptr, &peak);
  EXPECT_LE(std::abs(peak.x - mu), 2);
  EXPECT_LE(std::abs(peak.y - mv), 2);

  // Mirror sphere seen by an orthographic camera looking along +Z (v = -Z towards the viewer):
  // the point whose normal is the half vector of v and m reflects r = reflect(-v, n) = m.
  PrefilterOptions o;
  o.specular.size = 64;
  o.specular.levels = 4;
  o.dfgSize = 0;
  const PrefilteredEnvironment probe = prefilterEnvironment(cube, o);
  const Eigen::Vector3f v(0, 0, -1);
  const Eigen::Vector3f n = (m + v).normalized();
  const Eigen::Vector3f r = -v - 2.0f * n.dot(-v) * n;
  EXPECT_LT((r - m).norm(), 1e-5);
  EXPECT_GT(sampleSpecular(probe, r, 0.0f)[0], 25.0f);
  // The same point with a mirrored x (a flipped face) would miss it.
  EXPECT_LT(sampleSpecular(probe, Eigen::Vector3f(-r[0], r[1], r[2]), 0.0f)[0], 1.0f);
}

// --- DFG --------------------------------------------------------------------------------------

/// Heitz 2014 height-correlated Smith G2 / (4 n.l n.v), double, written independently.
double visibilityReference(double NoV, double NoL, double a) {
  auto lambda = [a](double c) {
    const double t2 = (1.0 - c * c) / (c * c);
    return 0.5 * (-1.0 + std::sqrt(1.0 + a * a * t2));
  };
  return 1.0 / (1.0 + lambda(NoV) + lambda(NoL)) / (4.0 * NoL * NoV);
}

/// (A, B, diffuse) by midpoint quadrature: specular over the half vector with the substitution
/// tan(theta_h) = alpha tan(psi) (so the peak is resolved at every roughness), diffuse over l.
cv::Vec3d dfgQuadrature(double NoV, double r) {
  const double a = r * r, a2 = a * a;
  const int np = 800, nf = 400;
  const double sv = std::sqrt(1 - NoV * NoV);
  double A = 0, B = 0, Dd = 0;
  for (int i = 0; i < np; ++i) {
    const double psi = (i + 0.5) / np * kPi / 2;
    const double th = std::atan(a * std::tan(psi));
    const double dth =
        a / (std::cos(psi) * std::cos(psi)) / (1 + a2 * std::tan(psi) * std::tan(psi));
    const double st = std::sin(th), ct = std::cos(th);
    const double den = st * st + ct * ct * a2;
    const double D = a2 / (kPi * den * den);
    for (int j = 0; j < nf; ++j) {
      const double ph = (j + 0.5) / nf * 2 * kPi;
      const double hx = st * std::cos(ph), hz = ct;
      const double VoH = sv * hx + NoV * hz;
      const double NoL = 2 * VoH * hz - NoV;
      if (VoH <= 0 || NoL <= 0) continue;
      const double w = D * visibilityReference(NoV, NoL, a) * NoL * 4 * VoH * st * dth *
                       (kPi / 2 / np) * (2 * kPi / nf);
      const double fc = std::pow(1 - VoH, 5);
      A += (1 - fc) * w;
      B += fc * w;
    }
  }
  const int nt = 400;
  for (int i = 0; i < nt; ++i) {
    const double th = (i + 0.5) / nt * kPi / 2;
    for (int j = 0; j < nf; ++j) {
      const double ph = (j + 0.5) / nf * 2 * kPi;
      const double lx = std::sin(th) * std::cos(ph), ly = std::sin(th) * std::sin(ph),
                   lz = std::cos(th);
      double hx = lx + sv, hy = ly, hz = lz + NoV;
      const double hl = std::sqrt(hx * hx + hy * hy + hz * hz);
      const double LoH = (lx * hx + ly * hy + lz * hz) / hl;
      const double f90 = 0.5 + 2 * r * LoH * LoH;
      const double fd =
          (1 + (f90 - 1) * std::pow(1 - lz, 5)) * (1 + (f90 - 1) * std::pow(1 - NoV, 5));
      Dd += fd / kPi * lz * std::sin(th) * (kPi / 2 / nt) * (2 * kPi / nf);
    }
  }
  return {A, B, Dd};
}

TEST(Dfg, MatchesNumericalIntegration) {
  const int n = 128;
  const cv::Mat dfg = computeDfg(n, 1024);
  ASSERT_EQ(dfg.type(), CV_32FC3);
  double worst = 0;
  for (int j : {0, 12, 40, 64, 100, 127}) {
    for (int i : {0, 3, 20, 64, 127}) {
      const cv::Vec3d q = dfgQuadrature((i + 0.5) / n, (j + 0.5) / n);
      const cv::Vec3f t = dfg.at<cv::Vec3f>(j, i);
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(t[c], q[c], 0.005)
            << "n.v texel " << i << ", roughness texel " << j << ", channel " << c;
        worst = std::max(worst, std::abs(t[c] - q[c]));
      }
    }
  }
  RecordProperty("worst_abs_difference", std::to_string(worst));
  // Energy: the specular lobe never reflects more than comes in.
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const cv::Vec3f t = dfg.at<cv::Vec3f>(j, i);
      EXPECT_LE(t[0] + t[1], 1.0f + 1e-3f);
    }
  // Smooth and head-on: all energy reflected (A + B -> 1); Burley at roughness 0, n.v = 1 is
  // 1 - 0.5 * integral of (1 - mu)^5 2 mu dmu = 1 - 1/42.
  const cv::Vec3f top = dfg.at<cv::Vec3f>(0, n - 1);
  EXPECT_NEAR(top[0] + top[1], 1.0, 0.005);
}

TEST(WhiteFurnace, ConstantRadianceGivesAlbedo) {
  const Cubemap white = Cubemap::create(32, CV_32FC3, cv::Scalar::all(1.0));
  PrefilterOptions o;
  o.specular.size = 32;
  o.specular.levels = 6;
  o.irradianceSize = 16;
  o.dfgSize = 32;
  o.dfgSamples = 1024;
  const PrefilteredEnvironment probe = prefilterEnvironment(white, o);
  ASSERT_EQ(probe.specular.size(), 6u);
  for (std::size_t l = 0; l < probe.specular.size(); ++l) {
    EXPECT_EQ(probe.specular[l].size(), 32 >> l);
    for (const cv::Mat& f : probe.specular[l].faces) {
      double lo, hi;
      cv::minMaxLoc(f.reshape(1), &lo, &hi);
      EXPECT_NEAR(lo, 1.0, 1e-4) << "level " << l;
      EXPECT_NEAR(hi, 1.0, 1e-4) << "level " << l;
    }
  }
  // Lambertian white: irradiance / pi = 1.
  for (const cv::Mat& f : probe.irradiance.faces) {
    double lo, hi;
    cv::minMaxLoc(f.reshape(1), &lo, &hi);
    EXPECT_NEAR(lo, 1.0, 1e-3);
    EXPECT_NEAR(hi, 1.0, 1e-3);
  }
  // GGX with f0 = 1: split sum prefiltered * (A + B) against the full integral of D V (n.l).
  for (float NoV : {0.2f, 0.5f, 0.9f}) {
    for (float r : {0.25f, 0.5f, 0.8f}) {
      const cv::Vec3f dfg = sampleDfg(probe.dfg, NoV, r);
      const cv::Vec3d q = dfgQuadrature(NoV, r);
      const double rendered = sampleSpecular(probe, unit(0.3f, -0.2f, 1), r)[1] * (dfg[0] + dfg[1]);
      EXPECT_NEAR(rendered / (q[0] + q[1]), 1.0, 0.01) << "n.v " << NoV << " roughness " << r;
    }
  }
}

TEST(Specular, MipZeroIsTheInputAndLowRoughnessConverges) {
  const int n = 64;
  auto field = [](const Eigen::Vector3f& d) {
    return cv::Vec3f(1 + 0.5f * d[0], 1 + 0.25f * d[1] * d[1], 2 - d[2]);
  };
  const Cubemap env = cubeOf(n, field);
  SpecularOptions o;
  o.size = n;
  o.levels = 5;
  const std::vector<Cubemap> levels = prefilterSpecular(env, o);
  for (int f = 0; f < 6; ++f)
    EXPECT_EQ(cv::norm(levels[0].faces[f], env.faces[f], cv::NORM_INF), 0.0);
  const Cubemap nearMirror = prefilterSpecularLevel(buildMipChain(env), 0.05f, n, 32);
  for (int f = 0; f < 6; ++f)
    EXPECT_LT(cv::norm(nearMirror.faces[f], env.faces[f], cv::NORM_INF), 5e-3);
}

// Issue 20 A.5: `ibl prefilter --levels 100` shifted the size by 99 bits (undefined behaviour).
TEST(Specular, LevelsAreBoundedByTheMipChain) {
  auto message = [](const SpecularOptions& o) -> std::string {
    try {
      o.validate();
    } catch (const PreconditionError& e) {
      return e.what();
    }
    return {};
  };
  SpecularOptions o;
  o.size = 256;  // mips 256, 128, ..., 1: at most log2(256) + 1 = 9 levels
  for (const int levels : {2, 7, 9}) {
    o.levels = levels;
    EXPECT_EQ(message(o), "") << levels;
  }
  for (const int levels : {1, 0, -3, 10, 32, 100}) {
    o.levels = levels;
    const std::string m = message(o);
    EXPECT_NE(m.find("levels " + std::to_string(levels)), std::string::npos) << m;
    EXPECT_NE(m.find("2 to log2(size) + 1 = 9"), std::string::npos) << m;
  }
  o.levels = 2;
  for (const int size : {0, 1, -256, 96}) {
    o.size = size;
    EXPECT_NE(message(o).find("power of two"), std::string::npos) << size;
  }
  // prefilterSpecular checks before it builds anything.
  o.size = 8;
  o.levels = 100;
  EXPECT_THROW(prefilterSpecular(Cubemap::create(8, CV_32FC3, cv::Scalar::all(1)), o),
               PreconditionError);
}

TEST(Specular, LobeMatchesBruteForceConvolution) {
  // A smooth lobe environment; the prefiltered value at the lobe axis against a dense quadrature
  // of sum L(l) pdf(l) (n.l) / sum pdf(l) (n.l) (the definition of the prefiltered radiance).
  const int n = 64;
  const Eigen::Vector3f axis(0, 0, 1);
  auto field = [&](const Eigen::Vector3f& d) {
    const float v = 0.2f + 4.0f * std::exp(6.0f * (d.dot(axis) - 1.0f));
    return cv::Vec3f(v, v, v);
  };
  const std::vector<Cubemap> mips = buildMipChain(cubeOf(n, field));
  for (float r : {0.3f, 0.6f}) {
    const float a = r * r;
    double num = 0, den = 0;
    const int nt = 600, nf = 64;
    for (int i = 0; i < nt; ++i) {
      const double th = (i + 0.5) / nt * kPi / 2;
      for (int j = 0; j < nf; ++j) {
        const double ph = (j + 0.5) / nf * 2 * kPi;
        const Eigen::Vector3f l(float(std::sin(th) * std::cos(ph)),
                                float(std::sin(th) * std::sin(ph)), float(std::cos(th)));
        const Eigen::Vector3f h = (l + axis).normalized();
        const double w = distributionGgx(h[2], a) / 4.0 * l[2] * std::sin(th);
        num += w * field(l)[0];
        den += w;
      }
    }
    const double expected = num / den;
    // Many samples and no filtering bias: the estimator converges to the definition.
    const double converged =
        sampleCubemap(prefilterSpecularLevel(mips, r, 16, 2048, 0.0f), axis)[0];
    EXPECT_NEAR(converged / expected, 1.0, 0.03) << "roughness " << r;
    // The default (32 samples, filtered importance sampling with bias 1) blurs a lobe this sharp
    // further: less peak, never more.
    const double fis = sampleCubemap(prefilterSpecularLevel(mips, r, 16, 32), axis)[0];
    EXPECT_LT(fis, expected * 1.02) << "roughness " << r;
    EXPECT_GT(fis, expected * 0.7) << "roughness " << r;
    RecordProperty("fis_over_expected_r" + std::to_string(r), std::to_string(fis / expected));
  }
}

TEST(SphericalHarmonics, LinearRadianceGivesExactIrradiance) {
  // L(d) = 1 + d.x: E(n) / pi = 1 + (2/3) n.x exactly (bands 0 and 1 only).
  const Cubemap env =
      cubeOf(48, [](const Eigen::Vector3f& d) { return cv::Vec3f(1 + d[0], 1, 1 - 0.5f * d[1]); });
  const SphericalHarmonics sh = projectSphericalHarmonics(env);
  EXPECT_NEAR(sh.coefficients[0][1], 4 * kPi * 0.282095, 1e-3);
  for (const Eigen::Vector3f& nrm :
       {unit(1, 0, 0), unit(-1, 0, 0), unit(0.3f, 0.5f, -0.2f), unit(0, 1, 0)}) {
    const cv::Vec3f e = sh.irradiance(nrm);
    EXPECT_NEAR(e[0], 1 + 2.0 / 3.0 * nrm[0], 1e-3);
    EXPECT_NEAR(e[1], 1, 1e-3);
    EXPECT_NEAR(e[2], 1 - 0.5 * 2.0 / 3.0 * nrm[1], 1e-3);
  }
}

TEST(Diffuse, ImportanceSampledAgreesWithSh2) {
  // White furnace: exactly 1 (the estimator is a mean of radiance samples). Linear radiance
  // L = 1 + d.x: E / pi = 1 + (2/3) n.x; 32 samples with filtered importance sampling within 3 %.
  const Cubemap white = Cubemap::create(32, CV_32FC3, cv::Scalar::all(1.0));
  const Cubemap wi = irradianceImportanceSampled(buildMipChain(white), 8, 32);
  for (const cv::Mat& f : wi.faces)
    EXPECT_LT(cv::norm(f, cv::Mat(f.size(), f.type(), cv::Scalar::all(1)), cv::NORM_INF), 1e-5);
  const Cubemap env =
      cubeOf(64, [](const Eigen::Vector3f& d) { return cv::Vec3f(1 + d[0], 1, 1); });
  const Cubemap is = irradianceImportanceSampled(buildMipChain(env), 16, 32);
  const Cubemap sh = irradianceCubemap(projectSphericalHarmonics(env), 16);
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 16; y += 3)
      for (int x = 0; x < 16; x += 3) {
        const Eigen::Vector3f n = cubeTexelDirection(f, x, y, 16);
        EXPECT_NEAR(is.faces[f].at<cv::Vec3f>(y, x)[0], 1 + 2.0 / 3.0 * n[0], 0.03);
        EXPECT_NEAR(sh.faces[f].at<cv::Vec3f>(y, x)[0], 1 + 2.0 / 3.0 * n[0], 1e-3);
      }
}

TEST(Parallax, BoxProxyHitsTheWall) {
  BoxProxy box{{-2, -1, -3}, {2, 1, 3}, {0, 0, 0}};
  EXPECT_LT((parallaxCorrect({1, 0, 0}, {1, 0, 0}, box) - Eigen::Vector3f(1, 0, 0)).norm(), 1e-6);
  // From (0.5, 0.5, 0) along (1, 1, 0)/sqrt2 the ray leaves through y = 1 at (1, 1, 0).
  EXPECT_LT((parallaxCorrect({0.5f, 0.5f, 0}, unit(1, 1, 0), box) - unit(1, 1, 0)).norm(), 1e-6);
  box.probePosition = {0, 0, 1};
  EXPECT_LT((parallaxCorrect({0.5f, 0.5f, 0}, unit(1, 1, 0), box) - unit(1, 1, -1)).norm(), 1e-6);
  // A point at the probe reflects unchanged.
  box.probePosition = {0.2f, -0.3f, 0.4f};
  EXPECT_LT(
      (parallaxCorrect(box.probePosition, unit(-0.3f, 0.8f, 0.1f), box) - unit(-0.3f, 0.8f, 0.1f))
          .norm(),
      1e-5);
}

}  // namespace
}  // namespace geomr
