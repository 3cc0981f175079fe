// Rectangular area lights by linearly transformed cosines (lighting/ltc.hpp, shaders/ltc.glsl)
// against references that do not use them: the closed-form form factor of a rectangle and
// Lambert's polygon formula for the diffuse term (exact), a Monte Carlo integral of GeoMR's GGX
// BRDF over the rectangle for the specular term (LTC is a fitted approximation), and the
// renderer's area light against the CPU evaluation.

#include <cmath>
#include <cstdio>
#include <random>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/lighting/brdf.hpp"
#include "geomr/lighting/ltc.hpp"
#include "geomr/lighting/renderer.hpp"
#include "lighting_test_support.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using test::facingPlane;

/// Form factor from a point (normal +z) to the rectangle [0, a] x [0, b] in the parallel plane
/// at height h, the normal through a corner (Howell's catalogue C-11, after Lambert 1760).
double cornerFormFactor(double a, double b, double h) {
  const double x = a / h, y = b / h;
  const double sx = std::sqrt(1.0 + x * x), sy = std::sqrt(1.0 + y * y);
  return (x / sx * std::atan(y / sx) + y / sy * std::atan(x / sy)) / (2.0 * M_PI);
}

/// The same for [x0, x1] x [y0, y1] at height h by signed superposition of corner rectangles.
double parallelFormFactor(double x0, double x1, double y0, double y1, double h) {
  auto g = [&](double x, double y) {
    const double s = (x < 0.0 ? -1.0 : 1.0) * (y < 0.0 ? -1.0 : 1.0);
    return s * cornerFormFactor(std::abs(x), std::abs(y), h);
  };
  return g(x1, y1) - g(x0, y1) - g(x1, y0) + g(x0, y0);
}

/// Lambert's polygon formula (corners relative to the point, normal n), with acos: the textbook
/// form, independent of the clipped edge sum of ltc.cpp.
double lambertPolygon(const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& n) {
  double sum = 0.0;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const Eigen::Vector3d a = corners[i].normalized();
    const Eigen::Vector3d b = corners[(i + 1) % corners.size()].normalized();
    sum += std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * n.dot(a.cross(b).normalized());
  }
  return std::abs(sum) / (2.0 * M_PI);
}

ltc::Rectangle rectangle(const Eigen::Vector3d& centre, const Eigen::Vector3d& halfU,
                         const Eigen::Vector3d& halfV, const Eigen::Vector3d& emit) {
  ltc::Rectangle r;
  r.centre = centre;
  r.halfU = halfU;
  r.halfV = halfV;
  r.emitDirection = emit.normalized();
  return r;
}

TEST(LtcDiffuse, MatchesTheClosedFormFactorOfAParallelRectangle) {
  // A rectangle facing down at heights 0.3 and 1 m over the point: centred, off-axis, and beside
  // the normal (not covering it).
  const Eigen::Vector3d n(0, 0, 1);
  for (double h : {0.3, 1.0}) {
    for (const Eigen::Vector4d& r :
         {Eigen::Vector4d(-0.3, 0.3, -0.2, 0.2), Eigen::Vector4d(-0.1, 0.5, 0.05, 0.45),
          Eigen::Vector4d(0.4, 1.2, -2.0, -0.7)}) {
      const Eigen::Vector3d c(0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]), h);
      const ltc::Rectangle light =
          rectangle(c, {0.5 * (r[1] - r[0]), 0, 0}, {0, 0.5 * (r[3] - r[2]), 0}, {0, 0, -1});
      const double expected = parallelFormFactor(r[0], r[1], r[2], r[3], h);
      EXPECT_NEAR(ltc::lambertRectangle(light, Eigen::Vector3d::Zero(), n), expected,
                  1e-4 * expected)
          << "h " << h << " rectangle " << r.transpose();
      // The diffuse term of the full response: albedo (1 - E_spec) F, here f0 = 0 and albedo 1.
      const Eigen::Vector2f ab = brdf::envBrdfApprox(1.0f, 0.5f);
      const ltc::Response s = ltc::shadeRectangle(light, Eigen::Vector3d::Zero(), n, n, 0.5f,
                                                  Eigen::Vector3f::Ones(), Eigen::Vector3f::Zero());
      EXPECT_NEAR(s.diffuse.x(), (1.0 - ab.y()) * expected, 1e-4 * expected);
    }
  }
}

TEST(LtcDiffuse, MatchesLambertsPolygonFormulaForTiltedAndHorizonCrossingRectangles) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.1, 1.0).normalized();
  // Tilted by 40 degrees about x, 0.8 m away, fully above the horizon.
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const ltc::Rectangle tilted =
      rectangle({0.2, 0.1, 0.8}, tilt * Eigen::Vector3d(0.3, 0, 0),
                tilt * Eigen::Vector3d(0, 0.2, 0), tilt * -Eigen::Vector3d::UnitZ());
  std::vector<Eigen::Vector3d> corners;
  for (const auto& [su, sv] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
    corners.push_back(tilted.centre + su * tilted.halfU + sv * tilted.halfV);
  }
  const double expected = lambertPolygon(corners, n);
  EXPECT_NEAR(ltc::lambertRectangle(tilted, Eigen::Vector3d::Zero(), n), expected, 1e-4 * expected);

  // A wall perpendicular to the surface (normal +z), at y = 0.5 m, reaching from 0.4 m below the
  // horizon to 0.6 m above it: only the part above the horizon lights the point, a rectangle
  // with an edge on the horizon.
  const Eigen::Vector3d up(0, 0, 1);
  const ltc::Rectangle wall = rectangle({0.1, 0.5, 0.1}, {0.35, 0, 0}, {0, 0, 0.5}, {0, -1, 0});
  const std::vector<Eigen::Vector3d> above = {
      {-0.25, 0.5, 0.0}, {0.45, 0.5, 0.0}, {0.45, 0.5, 0.6}, {-0.25, 0.5, 0.6}};
  const double expectedWall = lambertPolygon(above, up);
  EXPECT_NEAR(ltc::lambertRectangle(wall, Eigen::Vector3d::Zero(), up), expectedWall,
              1e-4 * expectedWall);
  // Entirely below the horizon, or seen from behind: no light.
  const ltc::Rectangle below = rectangle({0.0, 0.5, -0.6}, {0.3, 0, 0}, {0, 0, 0.2}, {0, -1, 0});
  EXPECT_EQ(ltc::lambertRectangle(below, Eigen::Vector3d::Zero(), up), 0.0);
  const ltc::Rectangle back = rectangle({0.0, 0.0, 1.0}, {0.3, 0, 0}, {0, 0.2, 0}, {0, 0, 1});
  EXPECT_EQ(ltc::lambertRectangle(back, Eigen::Vector3d::Zero(), up), 0.0);
}

TEST(Ltc, RejectsDegeneratePolygonsAndNodesOutsideTheTable) {
  EXPECT_THROW(ltc::clampedCosineIntegral({{0, 0, 1}, {1, 0, 1}}), PreconditionError);
  EXPECT_THROW(ltc::tableNode(ltc::kTableSize, 0), PreconditionError);
  EXPECT_THROW(ltc::tableNode(0, -1), PreconditionError);
}

/// Outgoing radiance per unit emitted radiance from `light` by Monte Carlo over its area:
/// int f(v, l) n.l cos_e / d^2 dA, jittered stratified samples, GeoMR's BRDF (Lambert diffuse).
Eigen::Vector3d monteCarlo(const ltc::Rectangle& light, const Eigen::Vector3d& n,
                           const Eigen::Vector3d& v, float roughness, const Eigen::Vector3f& albedo,
                           const Eigen::Vector3f& f0, int samplesPerSide) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double area = 4.0 * light.halfU.norm() * light.halfV.norm();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = 0; i < samplesPerSide; ++i) {
    for (int j = 0; j < samplesPerSide; ++j) {
      const double s = 2.0 * (i + u(rng)) / samplesPerSide - 1.0;
      const double t = 2.0 * (j + u(rng)) / samplesPerSide - 1.0;
      const Eigen::Vector3d d = light.centre + s * light.halfU + t * light.halfV;
      const double d2 = d.squaredNorm();
      const Eigen::Vector3d l = d / std::sqrt(d2);
      const double cosE = -l.dot(light.emitDirection);
      if (cosE <= 0.0) continue;
      const Eigen::Vector3f f =
          brdf::evaluateCos(n.cast<float>(), v.cast<float>(), l.cast<float>(), roughness, albedo,
                            f0, brdf::DiffuseModel::Lambert);
      sum += f.cast<double>() * cosE / d2;
    }
  }
  return sum * area / (static_cast<double>(samplesPerSide) * samplesPerSide);
}

Eigen::Vector3d sphericalDirection(double theta, double phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

/// Tolerance of the LTC specular term against Monte Carlo, relative, for f0 and the view angle
/// (measured errors in the comments, this table, 64^2 nodes). f0 = 1 (F = 1) measures the fit
/// alone; smaller f0 adds the error of splitting Fresnel as its average over the whole lobe
/// (Heitz et al. 2016, section 5.3), which grows towards grazing view for lights off the mirror
/// direction, where the lobe's tail sees another Fresnel than its peak.
double specularTolerance(float f0, double viewDeg) {
  if (f0 > 0.9f) return viewDeg <= 60.0 ? 0.05 : 0.20;  // measured: 4.2 %, 16 % at 75 degrees
  if (f0 > 0.4f) return viewDeg <= 60.0 ? 0.05 : 0.30;  // 4.2 %, 29 %
  return viewDeg <= 30.0 ? 0.05 : 0.80;                 // 3.0 %, 36 % at 60, 78 % at 75
}

TEST(LtcSpecular, MatchesMonteCarloOfGeomrsGgxOverTheRectangle) {
  // A 0.5 x 0.3 m rectangle 1 m from the point, facing it, centred on the mirror direction and
  // 20 degrees off it; metals with f0 (1, 0.5, 0.04) per channel. Errors relative to the Monte
  // Carlo value (512^2 jittered samples over the area, < 0.1 % noise).
  const Eigen::Vector3d n(0, 0, 1);
  const Eigen::Vector3f f0(1.0f, 0.5f, 0.04f);
  Eigen::Vector3d worst = Eigen::Vector3d::Zero(), sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (float roughness : {0.2f, 0.5f, 0.9f}) {
    for (double viewDeg : {0.0, 30.0, 60.0, 75.0}) {
      for (double offDeg : {0.0, 20.0}) {
        const Eigen::Vector3d v = sphericalDirection(viewDeg * M_PI / 180.0, 0.0);
        const Eigen::Vector3d mirror = 2.0 * n.dot(v) * n - v;
        const Eigen::Vector3d toLight =
            (Eigen::AngleAxisd(offDeg * M_PI / 180.0, Eigen::Vector3d::UnitY()) * mirror)
                .normalized();
        const Eigen::Vector3d u = toLight.cross(Eigen::Vector3d::UnitY()).normalized();
        const Eigen::Vector3d w = u.cross(toLight);
        const ltc::Rectangle light = rectangle(toLight, 0.25 * u, 0.15 * w, -toLight);
        const ltc::Response r = ltc::shadeRectangle(light, Eigen::Vector3d::Zero(), n, v, roughness,
                                                    Eigen::Vector3f::Zero(), f0);
        const Eigen::Vector3d mc =
            monteCarlo(light, n, v, roughness, Eigen::Vector3f::Zero(), f0, 512);
        const Eigen::Vector3d error = (r.specular.array() / mc.array() - 1.0).matrix();
        for (int c = 0; c < 3; ++c) {
          EXPECT_LT(std::abs(error[c]), specularTolerance(f0[c], viewDeg))
              << "roughness " << roughness << " view " << viewDeg << " deg, light " << offDeg
              << " deg off mirror, f0 " << f0[c] << ": LTC " << r.specular[c] << " MC " << mc[c];
        }
        worst = worst.cwiseMax(error.cwiseAbs());
        sum += error.cwiseAbs();
        ++count;
        std::printf(
            "roughness %.1f view %2.0f deg, %2.0f deg off mirror: LTC / MC - 1 = %+.4f "
            "%+.4f %+.4f (f0 1, 0.5, 0.04)\n",
            roughness, viewDeg, offDeg, error[0], error[1], error[2]);
      }
    }
  }
  std::printf("mean |LTC / MC - 1| %.4f %.4f %.4f, max %.4f %.4f %.4f (f0 1, 0.5, 0.04)\n",
              sum[0] / count, sum[1] / count, sum[2] / count, worst[0], worst[1], worst[2]);
}

TEST(LtcSpecular, DielectricResponseMatchesMonteCarloOfTheWholeBrdf) {
  // Diffuse (exact) plus specular (fitted) of a dielectric: the sum against Monte Carlo of the
  // whole BRDF (Lambert diffuse weighted by 1 - E_spec, GGX with f0 = 0.04).
  const Eigen::Vector3d n(0, 0, 1);
  const Eigen::Vector3d v = sphericalDirection(0.6, 0.0);
  const ltc::Rectangle light = rectangle({-0.4, 0.2, 0.8}, {0.2, 0, 0}, {0, 0.3, 0}, {0, 0, -1});
  const Eigen::Vector3f albedo(0.8f, 0.5f, 0.2f), f0 = Eigen::Vector3f::Constant(0.04f);
  for (float roughness : {0.2f, 0.5f, 0.9f}) {
    const ltc::Response r =
        ltc::shadeRectangle(light, Eigen::Vector3d::Zero(), n, v, roughness, albedo, f0);
    const Eigen::Vector3d mc = monteCarlo(light, n, v, roughness, albedo, f0, 512);
    const Eigen::Vector3d sum = r.specular + r.diffuse;
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(sum[c], mc[c], 0.05 * mc[c]) << "roughness " << roughness << " channel " << c;
    }
  }
}

TEST(LtcRender, AreaLitPlaneMatchesTheCpuEvaluation) {
  // A glossy metal and a dielectric plane 1 m in front of the camera under a 0.4 x 0.3 m panel
  // at z = 0.5 m emitting towards the plane (its reflection is in view). Material values are
  // exact in the 8-bit G-Buffer (153 / 255 = 0.6, 204 / 255 = 0.8; f0 = 0.04 is stored as
  // 10 / 255). 1 % for the half-float target and the GPU's bilinear filter weights.
  const CameraIntrinsics k = test::smallCamera();
  RenderOptions options;
  options.burleyDiffuse = false;
  options.fxaa = false;
  Renderer renderer(test::glContext(), k, options);
  Light panel;
  panel.type = Light::Type::Area;
  panel.position = {0.1f, -0.05f, 0.5f};
  panel.direction = {0.0f, 0.0f, 1.0f};
  panel.size = {0.4f, 0.3f};
  panel.intensity = 3.0f;
  panel.shadows = false;
  // The renderer's rectangle axes for direction +z: x and y (renderer.cpp frameAlong).
  const ltc::Rectangle light = rectangle({0.1, -0.05, 0.5}, {0.2, 0, 0}, {0, 0.15, 0}, {0, 0, 1});
  struct Case {
    Material material;
    Eigen::Vector3f albedo, f0;
  };
  Material metal;
  metal.baseColor = {0.8f, 0.8f, 0.8f};
  metal.metalness = 1.0f;
  metal.roughness = 0.6f;
  Material dielectric;
  dielectric.baseColor = {0.6f, 0.6f, 0.6f};
  dielectric.metalness = 0.0f;
  dielectric.reflectance = 0.5f;
  dielectric.roughness = 0.6f;
  const Case cases[] = {
      {metal, Eigen::Vector3f::Zero(), Eigen::Vector3f::Constant(0.8f)},
      {dielectric, Eigen::Vector3f::Constant(0.6f), Eigen::Vector3f::Constant(10.0f / 255.0f)}};
  for (const Case& c : cases) {
    RenderScene scene;
    scene.objects = {facingPlane(1.0f, 4.0f, c.material)};
    scene.environment.source = Environment::Source::Constant;
    scene.lights = {panel};
    const FrameInput frame{cv::Mat::zeros(k.height, k.width, CV_8UC3),
                           cv::Mat::zeros(k.height, k.width, CV_32FC1),
                           cv::Mat::zeros(k.height, k.width, CV_32FC3),
                           {},
                           {}};
    const RenderOutput out = renderer.render(scene, frame, true);
    // Against Monte Carlo: the fit's error, 2 % in the highlight (measured < 0.5 %), 20 % in its
    // tail at a tenth of the peak (measured 10 % and 15 % on the metal, < 0.5 % on the
    // dielectric, whose diffuse term is exact).
    for (const auto& [u, v, tolerance] :
         {std::tuple{80, 60, 0.02}, {100, 50, 0.02}, {40, 90, 0.2}, {140, 20, 0.2}}) {
      const Eigen::Vector3d p = test::pixelRay(k, u, v) / test::pixelRay(k, u, v).z();
      const ltc::Response r =
          ltc::shadeRectangle(light, p, {0, 0, -1}, -p.normalized(), 0.6f, c.albedo, c.f0);
      const double expected = panel.intensity * (r.specular.x() + r.diffuse.x());
      const double mc =
          panel.intensity *
          monteCarlo(rectangle(light.centre - p, light.halfU, light.halfV, light.emitDirection),
                     {0, 0, -1}, -p.normalized(), 0.6f, c.albedo, c.f0, 256)
              .x();
      const float got = out.hdr.at<cv::Vec3f>(v, u)[0];
      EXPECT_NEAR(got, expected, 0.01 * expected) << "pixel " << u << ", " << v;
      EXPECT_NEAR(got, mc, tolerance * mc) << "pixel " << u << ", " << v << " against Monte Carlo";
    }
  }
}

}  // namespace
}  // namespace geomr
