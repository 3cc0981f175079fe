// The GL prefilter (docs/design.md section 8) against the CPU reference of ibl.hpp, headless on
// llvmpipe: mip 0 is the input (which also checks the face order and orientation of the layered
// rendering), a constant environment stays constant at every mip (white furnace of the filter), GL
// and CPU agree at a mid roughness, bad input is rejected.

#include <cmath>
#include <iostream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "cubemap_test_support.hpp"
#include "geomr/core/error.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/gl_ibl.hpp"
#include "geomr/lighting/ibl.hpp"
#include "render_test_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

using test::cubeOf;

/// A field that differs on every face and along both face axes, with a sharp-ish light.
cv::Vec3f field(const Eigen::Vector3f& d) {
  const float light = std::exp(8.0f * (d.dot(Eigen::Vector3f(0.3f, -0.8f, 0.5f).normalized()) - 1));
  return cv::Vec3f(1 + 0.5f * d[0] + 4 * light, 1 + 0.25f * d[1] * d[1], 2 - d[2] + light);
}

TEST(GlPrefilter, MipZeroIsTheInputOnEveryFace) {
  const Cubemap env = cubeOf(32, field);
  SpecularOptions o;
  o.size = 32;
  o.levels = 4;
  GlPrefilter gl(test::glContext());
  const std::vector<Cubemap> levels = gl.prefilterSpecular(env, o);
  ASSERT_EQ(levels.size(), 4u);
  for (int f = 0; f < 6; ++f) {
    EXPECT_LE(cv::norm(levels[0].faces[f], env.faces[f], cv::NORM_INF), 1e-5) << "face " << f;
  }
  for (int i = 0; i < 4; ++i) EXPECT_EQ(levels[i].size(), 32 >> i);
}

TEST(GlPrefilter, ConstantEnvironmentStaysConstantAtEveryMip) {
  const Cubemap white = Cubemap::create(32, CV_32FC3, cv::Scalar(0.8, 1.0, 1.25));
  SpecularOptions o;
  o.size = 32;
  o.levels = 6;
  GlPrefilter gl(test::glContext());
  const std::vector<Cubemap> levels = gl.prefilterSpecular(white, o);
  for (std::size_t i = 0; i < levels.size(); ++i) {
    for (int f = 0; f < 6; ++f) {
      const Cubemap expected =
          Cubemap::create(levels[i].size(), CV_32FC3, cv::Scalar(0.8, 1.0, 1.25));
      EXPECT_LE(cv::norm(levels[i].faces[f], expected.faces[f], cv::NORM_INF), 1e-5)
          << "mip " << i << " face " << f;
    }
  }
  const Cubemap irradiance = gl.irradianceImportanceSampled(white, 16, 32);
  for (int f = 0; f < 6; ++f) EXPECT_NEAR(cv::mean(irradiance.faces[f])[1], 1.0, 1e-5);
}

TEST(GlPrefilter, AgreesWithTheCpuPrefilterAtMidRoughness) {
  // Same sample sets, so the difference is the texture filtering: GL's seamless bilinear and
  // trilinear against sampleCubemap and buildMipChain. Measured on llvmpipe: 0.11 % mean, 2.1 %
  // largest (at face corners, where GL's seamless filter and sampleCubemap's extrapolated
  // neighbours weigh the three faces differently), relative to the level's mean radiance.
  const Cubemap env = cubeOf(64, field);
  SpecularOptions o;
  o.size = 64;
  o.levels = 5;  // mip 2: perceptual roughness 0.5
  GlPrefilter gl(test::glContext());
  const std::vector<Cubemap> gpu = gl.prefilterSpecular(env, o);
  const std::vector<Cubemap> cpu = prefilterSpecular(env, o);
  double worst = 0.0, sum = 0.0, mean = 0.0, count = 0.0;
  for (int f = 0; f < 6; ++f) {
    cv::Mat diff;
    cv::absdiff(gpu[2].faces[f], cpu[2].faces[f], diff);
    double hi;
    cv::minMaxLoc(diff.reshape(1), nullptr, &hi);
    worst = std::max(worst, hi);
    sum += cv::sum(diff.reshape(1))[0];
    mean += cv::sum(cpu[2].faces[f].reshape(1))[0];
    count += static_cast<double>(diff.total() * 3);
  }
  mean /= count;
  std::cout << "GL vs CPU GGX prefilter, roughness 0.5, 16 px: max " << worst / mean
            << " of the mean radiance " << mean << ", mean " << sum / count / mean << "\n";
  EXPECT_LE(worst / mean, 0.03);
  EXPECT_LE(sum / count / mean, 0.003);
  RecordProperty("max_relative", std::to_string(worst / mean));
}

TEST(GlPrefilter, RefilterKeepsTheProbeLayout) {
  const Cubemap env = cubeOf(32, field);
  PrefilterOptions o;
  o.specular.size = 32;
  o.specular.levels = 4;
  o.irradianceSize = 8;
  GlPrefilter gl(test::glContext());
  PrefilteredEnvironment probe;
  gl.refilter(probe, env, o);
  EXPECT_EQ(probe.specular.size(), 4u);
  EXPECT_EQ(probe.irradiance.size(), 8);
  const Cubemap sh = irradianceCubemap(projectSphericalHarmonics(env), 8);
  for (int f = 0; f < 6; ++f)
    EXPECT_LE(cv::norm(probe.irradiance.faces[f], sh.faces[f], cv::NORM_INF), 1e-6);
  EXPECT_GT(gl.lastTiming().cpuMs, 0.0);
}

TEST(GlPrefilter, BadInputIsAPreconditionError) {
  GlPrefilter gl(test::glContext());
  SpecularOptions o;
  o.size = 16;
  o.levels = 3;
  EXPECT_THROW(gl.prefilterSpecular(Cubemap::create(24), o), PreconditionError);
  EXPECT_THROW(gl.prefilterSpecular(Cubemap::create(16, CV_32FC1), o), PreconditionError);
  o.size = 12;
  EXPECT_THROW(gl.prefilterSpecular(Cubemap::create(16), o), PreconditionError);
}

}  // namespace
}  // namespace geomr
