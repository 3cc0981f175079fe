// Lighting against physics and geometry: the BRDF's normalisation and energy, Lambertian
// radiometry, GGX highlights against the CPU reference, shadows across worlds against the
// analytic shadow of a sphere, the camera-image round trip, and a golden image.

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/brdf.hpp"
#include "geomr/lighting/renderer.hpp"
#include "lighting_test_support.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using test::facingPlane;

using test::glContext;
using test::pixelRay;
using test::raySphere;

Eigen::Vector3f sphericalDir(double theta, double phi) {
  return Eigen::Vector3f(static_cast<float>(std::sin(theta) * std::cos(phi)),
                         static_cast<float>(std::sin(theta) * std::sin(phi)),
                         static_cast<float>(std::cos(theta)));
}

TEST(Brdf, GgxIsNormalisedOverProjectedHalfVectors) {
  // int D(h) (n.h) dw_h = 1 (Walter et al. 2007), by midpoint quadrature over theta_h.
  for (float alpha : {0.05f, 0.2f, 0.5f, 1.0f}) {
    double sum = 0.0;
    constexpr int kSteps = 200000;
    for (int i = 0; i < kSteps; ++i) {
      const double t = (i + 0.5) / kSteps * M_PI / 2, dt = M_PI / 2 / kSteps;
      sum += brdf::distributionGgx(static_cast<float>(std::cos(t)), alpha) * std::cos(t) *
             std::sin(t) * dt * 2 * M_PI;
    }
    EXPECT_NEAR(sum, 1.0, 2e-3) << "alpha " << alpha;
  }
}

TEST(Brdf, DirectionalAlbedoNeverExceedsOne) {
  // Energy is never created: int f cos dw_l <= 1. Estimated with GGX importance sampling of the
  // half vector (pdf(l) = D (n.h) / (4 v.h)) on a stratified grid, so sharp lobes are resolved.
  // A white metal (f0 = 1; single-scattering GGX loses energy) and a white dielectric with
  // Lambert diffuse, whose diffuse lobe is weighted by 1 - E_spec. (Burley diffuse brightens
  // grazing retro-reflection and is not energy conserving by design, Burley 2012.)
  const Eigen::Vector3f n(0, 0, 1);
  for (float roughness : {0.1f, 0.3f, 0.6f, 1.0f}) {
    const float a = roughness * roughness;
    for (double viewAngle : {0.0, 0.6, 1.2}) {
      const Eigen::Vector3f v = sphericalDir(viewAngle, 0.0);
      for (int metal = 0; metal < 2; ++metal) {
        const Eigen::Vector3f f0 = Eigen::Vector3f::Constant(metal ? 1.0f : 0.04f);
        const float albedo = metal ? 0.0f : 1.0f;
        // Specular part by importance sampling, diffuse part (Lambert) by cosine quadrature.
        double spec = 0.0;
        constexpr int kU = 512, kV = 256;
        for (int i = 0; i < kU; ++i) {
          for (int j = 0; j < kV; ++j) {
            const double e1 = (i + 0.5) / kU, e2 = (j + 0.5) / kV;
            const double cosT = std::sqrt((1.0 - e1) / (1.0 + (a * a - 1.0) * e1));
            const Eigen::Vector3f h = sphericalDir(std::acos(cosT), 2 * M_PI * e2);
            const Eigen::Vector3f l = 2.0f * v.dot(h) * h - v;
            const float NoL = n.dot(l), VoH = v.dot(h), NoH = n.dot(h);
            if (NoL <= 0.0f || VoH <= 0.0f) continue;
            const Eigen::Vector3f fr = brdf::evaluateCos(
                n, v, l, roughness, Eigen::Vector3f::Zero(), f0, brdf::DiffuseModel::Lambert);
            const double pdf = brdf::distributionGgx(NoH, a) * NoH / (4.0 * VoH);
            spec += fr.x() / pdf / (kU * kV);
          }
        }
        // Lambert: int (A w / pi) cos dw = A w, w = 1 - E_spec(n.v).
        const Eigen::Vector2f ab = brdf::envBrdfApprox(std::max(v.z(), 1e-4f), roughness);
        const double total =
            spec + albedo * std::clamp(1.0f - (f0.x() * ab.x() + ab.y()), 0.0f, 1.0f);
        // 2.5 % for the error of Karis's fit of E_spec against the integrated lobe, which
        // underestimates it towards grazing view (up to 7 % at 86 degrees; a DFG table from the
        // IBL module removes that error).
        EXPECT_LE(total, 1.025) << roughness << " " << viewAngle << " metal " << metal;
        EXPECT_GT(total, 0.25) << roughness << " " << viewAngle;
      }
    }
  }
}

FrameInput emptyFrame(const CameraIntrinsics& k) {
  return {cv::Mat::zeros(k.height, k.width, CV_8UC3),
          cv::Mat::zeros(k.height, k.width, CV_32FC1),
          cv::Mat::zeros(k.height, k.width, CV_32FC3),
          {},
          {}};
}

RenderOptions exactOptions() {
  RenderOptions o;
  o.burleyDiffuse = false;
  o.fxaa = false;
  return o;
}

TEST(Radiometry, LambertianPlaneUnderDirectionalAndPointLights) {
  const CameraIntrinsics k = test::smallCamera();
  Renderer renderer(glContext(), k, exactOptions());
  Material m;
  m.baseColor = {0.6f, 0.5f, 0.4f};
  m.reflectance = 0.0f;  // f0 = 0: no specular lobe
  m.roughness = 1.0f;
  RenderScene scene;
  scene.objects = {facingPlane(1.0f, 2.0f, m)};
  scene.environment.source = Environment::Source::Constant;
  const float E = 2.5f;
  for (double theta : {0.0, 0.5, 1.0, 1.3}) {
    Light sun;
    sun.intensity = E;
    // Towards the light: (sin t, 0, -cos t); the light travels the other way.
    sun.direction = Eigen::Vector3f(static_cast<float>(-std::sin(theta)), 0.0f,
                                    static_cast<float>(std::cos(theta)));
    sun.shadows = false;
    scene.lights = {sun};
    const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
    const cv::Vec3f got = out.hdr.at<cv::Vec3f>(60, 80);
    for (int c = 0; c < 3; ++c) {
      const double expected = m.baseColor[c] * E * std::cos(theta) / M_PI;
      EXPECT_NEAR(got[c], expected, 0.01 * expected) << "theta " << theta << " channel " << c;
    }
  }
  // A point light 0.5 m in front of the plane's centre: E = I / d^2 at normal incidence.
  Light bulb;
  bulb.type = Light::Type::Point;
  bulb.intensity = 0.8f;
  bulb.position = {0.0f, 0.0f, 0.5f};
  bulb.range = 100.0f;
  scene.lights = {bulb};
  const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
  // Pixel (80, 60) is 0.5 px off the axis: its point is 1.8 mm from the centre (cos ~ 1).
  const Eigen::Vector3d p = pixelRay(k, 80, 60) / pixelRay(k, 80, 60).z();
  const Eigen::Vector3d d = Eigen::Vector3d(0, 0, 0.5) - p;
  const double cosTheta = d.normalized().dot(Eigen::Vector3d(0, 0, -1));
  for (int c = 0; c < 3; ++c) {
    const double expected = m.baseColor[c] * 0.8 / d.squaredNorm() * cosTheta / M_PI;
    EXPECT_NEAR(out.hdr.at<cv::Vec3f>(60, 80)[c], expected, 0.01 * expected);
  }
}

TEST(Radiometry, GgxSphereMatchesCpuReference) {
  const CameraIntrinsics k = test::smallCamera();
  RenderOptions o = exactOptions();
  o.burleyDiffuse = true;
  Renderer renderer(glContext(), k, o);
  const Eigen::Vector3d c(0.05, -0.02, 1.3);
  const double r = 0.35;
  Material m;
  m.baseColor = {0.7f, 0.3f, 0.2f};
  m.roughness = 0.35f;
  m.metalness = 0.3f;
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(static_cast<float>(r), 256, 128));
  ball.objectToWorld.block<3, 1>(0, 3) = c.cast<float>();
  ball.material = m;
  RenderScene scene;
  scene.objects = {ball};
  scene.environment.source = Environment::Source::Constant;
  Light sun;
  sun.intensity = 3.0f;
  sun.direction = Eigen::Vector3f(0.4f, 0.5f, 1.0f).normalized();
  sun.shadows = false;
  scene.lights = {sun};
  const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
  const Eigen::Vector3f l = -sun.direction;
  int checked = 0;
  double worst = 0.0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d d = pixelRay(k, u, v);
      const auto t = raySphere(Eigen::Vector3d::Zero(), d, c, r);
      // Stay 3 px inside the silhouette (facets and partial pixels).
      if (!t || !raySphere(Eigen::Vector3d::Zero(), d, c, r - 3.0 * r / 60.0)) continue;
      const auto normalAt = [&](int x, int y) {
        const Eigen::Vector3d ray = pixelRay(k, x, y);
        return ((*raySphere(Eigen::Vector3d::Zero(), ray, c, r) * ray - c) / r).eval();
      };
      const Eigen::Vector3d n0 = normalAt(u, v);
      const Eigen::Vector3f n = n0.cast<float>();
      const Eigen::Vector3f view = (-d).cast<float>();
      // Geometric specular antialiasing (gbuffer_virtual.frag): the lobe widens by the normal's
      // screen-space derivatives, alpha^2 + min(2 * 0.15 * (|dn/du|^2 + |dn/dv|^2), 0.2), taken
      // as GLSL does within the 2 x 2 pixel quad, and stored in 8 bits (GB1.a).
      const int u0 = u - u % 2, v0 = v - v % 2;
      const double dn2 = (normalAt(u0 + 1, v) - normalAt(u0, v)).squaredNorm() +
                         (normalAt(u, v0 + 1) - normalAt(u, v0)).squaredNorm();
      const double alpha = static_cast<double>(m.roughness) * m.roughness;
      const double filtered = std::pow(alpha * alpha + std::min(2.0 * 0.15 * dn2, 0.2), 0.25);
      const auto roughness = static_cast<float>(std::round(filtered * 255.0) / 255.0);
      const Eigen::Vector3f expected =
          brdf::evaluateCos(n, view, l, roughness, m.diffuseAlbedo(), m.f0()) * sun.intensity;
      const cv::Vec3f got = out.hdr.at<cv::Vec3f>(v, u);
      for (int ch = 0; ch < 3; ++ch) {
        const double err = std::abs(got[ch] - expected[ch]) / (expected[ch] + 0.01);
        worst = std::max(worst, err);
      }
      ++checked;
    }
  }
  EXPECT_GT(checked, 3000);
  // Tolerance: RGBA16F storage (0.05 %), the 24-bit normal (< 0.1 degree) and the mesh's
  // interpolated normals move a GGX lobe of roughness 0.35 by a few percent at most.
  EXPECT_LT(worst, 0.03);
}

TEST(Radiometry, WhiteFurnaceCreatesNoEnergy) {
  const CameraIntrinsics k = test::smallCamera();
  Renderer renderer(glContext(), k, exactOptions());
  RenderScene scene;
  for (float roughness : {0.05f, 0.5f, 1.0f}) {
    for (float metal : {0.0f, 1.0f}) {
      Material m;
      m.baseColor = {1.0f, 1.0f, 1.0f};
      m.roughness = roughness;
      m.metalness = metal;
      m.reflectance = 1.0f;
      SceneObject ball;
      ball.mesh = std::make_shared<Mesh>(makeSphere(0.3f));
      ball.objectToWorld(2, 3) = 1.2f;
      ball.material = m;
      scene.objects = {ball};
      scene.environment.source = Environment::Source::Constant;
      scene.environment.radiance = {1.0f, 1.0f, 1.0f};
      const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
      double maxValue = 0.0;
      cv::minMaxLoc(out.hdr.reshape(1), nullptr, &maxValue);
      EXPECT_LE(maxValue, 1.0 + 5e-3) << roughness << " " << metal;
      EXPECT_GT(maxValue, 0.4);
    }
  }
}

/// A tilted real floor, a virtual sphere resting above it, a directional light at 35 degrees.
struct ShadowScene {
  CameraIntrinsics k = test::smallCamera(320, 240);
  Eigen::Vector3d up = Eigen::Vector3d(0.0, -0.8, -0.6).normalized();  // towards the camera
  double d = -1.0;                                                     // up . p = d on the floor
  test::PlaneFrame floor = test::planeFrame(k, up, d, {150, 140, 130});
  double radius = 0.12;
  Eigen::Vector3d centre;
  Eigen::Vector3d toLight;
  ShadowScene() {
    const Eigen::Vector3d onFloor = pixelRay(k, 170, 140) * (d / up.dot(pixelRay(k, 170, 140)));
    centre = onFloor + up * (radius + 0.05);
    const Eigen::Vector3d tangent = up.cross(Eigen::Vector3d::UnitX()).normalized();
    toLight = (up * std::cos(0.6) + tangent * std::sin(0.6)).normalized();
  }
  RenderScene scene() const {
    RenderScene s;
    SceneObject ball;
    ball.mesh = std::make_shared<Mesh>(makeSphere(static_cast<float>(radius), 128, 64));
    ball.objectToWorld.block<3, 1>(0, 3) = centre.cast<float>();
    s.objects = {ball};
    Light sun;
    sun.intensity = 3.0f;
    sun.direction = (-toLight).cast<float>();
    s.lights = {sun};
    s.environment.source = Environment::Source::Constant;
    return s;
  }
};

TEST(Shadows, SphereShadowOnRealFloorMatchesAnalyticShadow) {
  ShadowScene s;
  RenderOptions o = exactOptions();
  Renderer renderer(glContext(), s.k, o);
  const RenderOutput out =
      renderer.render(s.scene(), {s.floor.color, s.floor.depth, s.floor.normals, {}, {}}, true);
  int both = 0, either = 0, expectedCount = 0;
  for (int v = 0; v < s.k.height; ++v) {
    for (int u = 0; u < s.k.width; ++u) {
      const Eigen::Vector3d ray = pixelRay(s.k, u, v);
      if (raySphere(Eigen::Vector3d::Zero(), ray, s.centre, s.radius)) continue;  // ball in view
      const float z = s.floor.depth.at<float>(v, u);
      if (!(z > 0.0f)) continue;
      const Eigen::Vector3d p = ray * (z / ray.z());
      // Shadowed when the ray from the floor point towards the light meets the sphere.
      const bool expected = raySphere(p, s.toLight, s.centre, s.radius).has_value();
      const bool got = out.shadow.at<std::uint8_t>(v, u) < 128;
      both += expected && got;
      either += expected || got;
      expectedCount += expected;
    }
  }
  ASSERT_GT(expectedCount, 1000);
  const double iou = static_cast<double>(both) / either;
  EXPECT_GT(iou, 0.95) << "IoU " << iou << " over " << expectedCount << " shadow pixels";
  // Differential rendering (Algorithm 4.8): shadowed real pixels are the camera colour times
  // the shadow ratio (0 without ambient light), lit ones keep the camera colour.
  const cv::Vec3b lit = out.image.at<cv::Vec3b>(230, 10);
  EXPECT_NEAR(lit[0], 150, 1);
  EXPECT_NEAR(lit[2], 130, 1);
}

TEST(Shadows, RealGeometryShadowsVirtualObjects) {
  const CameraIntrinsics k = test::smallCamera();
  auto wall = test::planeFrame(k, {0, 0, -1}, -2.0);
  const Eigen::Vector3d c(0.2, 0.0, 1.5);
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(0.15f));
  ball.objectToWorld.block<3, 1>(0, 3) = c.cast<float>();
  RenderScene scene;
  scene.objects = {ball};
  Light sun;
  sun.intensity = 3.0f;
  sun.direction = Eigen::Vector3f(0.5f, 0.0f, 1.0f).normalized();
  scene.lights = {sun};
  scene.environment.source = Environment::Source::Constant;
  Renderer renderer(glContext(), k, exactOptions());
  const RenderOutput open =
      renderer.render(scene, {wall.color, wall.depth, wall.normals, {}, {}}, true);
  // A real box face at z = 1.0 m between the ball and the light (x from -0.25 to 0.1 m).
  cv::Mat depth = wall.depth.clone();
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const double x = (u - k.cx) / k.fx, y = (v - k.cy) / k.fy;  // at z = 1
      if (x > -0.25 && x < 0.1 && std::abs(y) < 0.3) depth.at<float>(v, u) = 1.0f;
    }
  const RenderOutput blocked =
      renderer.render(scene, {wall.color, depth, wall.normals, {}, {}}, true);
  double litOpen = 0.0, litBlocked = 0.0;
  int n = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      if (!open.virtualMask.at<std::uint8_t>(v, u) || !blocked.virtualMask.at<std::uint8_t>(v, u))
        continue;
      litOpen += cv::sum(open.hdr.at<cv::Vec3f>(v, u))[0];
      litBlocked += cv::sum(blocked.hdr.at<cv::Vec3f>(v, u))[0];
      ++n;
    }
  ASSERT_GT(n, 100);
  EXPECT_GT(litOpen, 0.5 * n);
  EXPECT_LT(litBlocked, 0.1 * litOpen);
}

// The camera image's round trip through the HDR pipeline (every response, fixed and automatic
// exposure): CameraResponse.UntouchedRealPixelsKeepTheCameraValueUnderEveryResponse.

/// Filament-style updateOrCompare: GEOMR_UPDATE_GOLDEN=1 rewrites the file.
void compareGolden(const cv::Mat& rgb, const std::string& name) {
  const std::string path = std::string(GEOMR_GOLDEN_DIR) + "/" + name;
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const char* update = std::getenv("GEOMR_UPDATE_GOLDEN");
  if (update && std::string(update) == "1") {
    ASSERT_TRUE(cv::imwrite(path, bgr));
    GTEST_SKIP() << "updated " << path;
  }
  const cv::Mat golden = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(golden.empty()) << path << " missing: run with GEOMR_UPDATE_GOLDEN=1";
  ASSERT_EQ(golden.size(), bgr.size());
  cv::Mat diff;
  cv::absdiff(golden, bgr, diff);
  const double mean = cv::mean(diff.reshape(1))[0];
  const int large = cv::countNonZero(diff.reshape(1) > 16);
  // Rasterisers differ in the last bit and in edge pixels: allow a small mean and few outliers.
  EXPECT_LT(mean, 0.5) << name;
  EXPECT_LT(large, static_cast<int>(0.005 * diff.total() * 3)) << name;
}

TEST(Golden, SmallMixedRealityScene) {
  const CameraIntrinsics k = test::smallCamera();
  ShadowScene s;
  auto floor = test::planeFrame(k, s.up, s.d, {150, 140, 130});
  for (int v = 0; v < k.height; ++v)  // a checker texture on the real floor
    for (int u = 0; u < k.width; ++u)
      if (((u / 10) + (v / 10)) % 2) floor.color.at<cv::Vec3b>(v, u) = {90, 110, 140};
  RenderScene scene;
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(0.12f));
  ball.objectToWorld.block<3, 1>(0, 3) = Eigen::Vector3f(-0.15f, 0.12f, 1.35f);
  ball.material.baseColor = {0.9f, 0.9f, 0.9f};
  ball.material.metalness = 1.0f;
  ball.material.roughness = 0.15f;
  SceneObject ring;
  ring.mesh = std::make_shared<Mesh>(makeTorus(0.1f, 0.035f));
  ring.objectToWorld.topLeftCorner<3, 3>() =
      Eigen::AngleAxisf(0.6f, Eigen::Vector3f::UnitX()).toRotationMatrix();
  ring.objectToWorld.block<3, 1>(0, 3) = Eigen::Vector3f(0.2f, 0.15f, 1.4f);
  ring.material.baseColor = {0.8f, 0.2f, 0.1f};
  ring.material.roughness = 0.4f;
  scene.objects = {ball, ring};
  Light sun;
  sun.intensity = 2.5f;
  sun.direction = Eigen::Vector3f(0.3f, 1.0f, 0.4f).normalized();
  Light spot;
  spot.type = Light::Type::Spot;
  spot.intensity = 1.5f;
  spot.color = {0.6f, 0.8f, 1.0f};
  spot.position = {0.0f, -0.4f, 0.8f};
  spot.direction = Eigen::Vector3f(0.0f, 1.0f, 0.8f).normalized();
  spot.outerAngle = 0.6f;
  spot.innerAngle = 0.4f;
  scene.lights = {sun, spot};
  Renderer renderer(glContext(), k);
  const RenderOutput out =
      renderer.render(scene, {floor.color, floor.depth, floor.normals, {}, {}});
  compareGolden(out.image, "small_scene.png");
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

TEST(Environment, PrefilteredMapsLightAsTheSplitSumSays) {
  // A constant environment of radiance L as cube maps (every mip and the irradiance constant)
  // and a constant DFG table (A, B): every surface returns L (albedo (1 - E) + E), E = f0 A + B.
  const CameraIntrinsics k = test::smallCamera();
  auto maps = std::make_shared<EnvironmentMaps>();
  const cv::Vec3f L(0.5f, 0.4f, 0.3f);
  for (int mip = 0; mip < 5; ++mip) {
    std::array<cv::Mat, 6> faces;
    for (auto& f : faces) f = cv::Mat(32 >> mip, 32 >> mip, CV_32FC3, cv::Scalar(L[0], L[1], L[2]));
    maps->specular.push_back(faces);
  }
  for (auto& f : maps->irradiance) f = cv::Mat(8, 8, CV_32FC3, cv::Scalar(L[0], L[1], L[2]));
  const float A = 0.8f, B = 0.05f;
  maps->dfg = cv::Mat(16, 16, CV_32FC3, cv::Scalar(A, B, 1.0f));
  RenderScene scene;
  scene.environment.source = Environment::Source::Maps;
  scene.environment.maps = maps;
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(0.3f));
  ball.objectToWorld(2, 3) = 1.2f;
  ball.material.baseColor = {0.6f, 0.5f, 0.4f};
  ball.material.metalness = 0.5f;
  scene.objects = {ball};
  Renderer renderer(glContext(), k, exactOptions());
  const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
  const Eigen::Vector3f albedo = ball.material.diffuseAlbedo(), f0 = ball.material.f0();
  const cv::Vec3f got = out.hdr.at<cv::Vec3f>(60, 80);
  for (int c = 0; c < 3; ++c) {
    const float e = f0[c] * A + B;
    const float expected = L[c] * (albedo[c] * (1.0f - e) + e);
    EXPECT_NEAR(got[c], expected, 2e-3f * expected + 1e-3f) << c;
  }
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

TEST(Exposure, HistogramAdaptsTowardsTheTarget) {
  // A virtual Lambertian plane filling the view returns L = albedo E / pi everywhere; the
  // exposure moves geometrically (in log2) towards target / L by the adaptation rate per frame.
  const CameraIntrinsics k = test::smallCamera();
  RenderOptions o = exactOptions();
  o.exposure.automatic = true;
  o.exposure.target = 0.18f;
  o.exposure.adaptationRate = 0.5f;
  Renderer renderer(glContext(), k, o);
  Material m;
  m.baseColor = {0.5f, 0.5f, 0.5f};
  m.reflectance = 0.0f;
  RenderScene scene;
  scene.objects = {facingPlane(1.0f, 4.0f, m)};
  scene.environment.source = Environment::Source::Constant;
  Light sun;
  sun.direction = {0.0f, 0.0f, 1.0f};
  sun.intensity = 4.0f;
  sun.shadows = false;
  scene.lights = {sun};
  const double L = 0.5 * 4.0 / M_PI;
  const double wanted = 0.18 / L;
  float exposure = 1.0f;
  for (int i = 0; i < 12; ++i) exposure = renderer.render(scene, emptyFrame(k)).exposure;
  // After 11 updates at rate 0.5 the log error is 2^-11 of the first; bins are 18/64 EV wide.
  EXPECT_NEAR(std::log2(exposure), std::log2(wanted), 0.15);
}

// adaptExposure on the CPU. Expected values come from its documented model: a luminance L that
// falls into a histogram bin is represented by the bin's centre, the target exposure maps that
// to the key (E* = target / L), and each frame moves log2 E the share a of the way to log2 E*.

/// Half the width of a histogram bin, EV: the furthest a luminance lies from its bin's centre.
constexpr double kHalfBinEv =
    0.5 * (kExposureHistogramMaxEv - kExposureHistogramMinEv) / kExposureHistogramBins;

/// The luminance at the centre of histogram bin `bin` (represented without quantisation error).
float binCentreLuminance(int bin) {
  const double width =
      (kExposureHistogramMaxEv - kExposureHistogramMinEv) / double(kExposureHistogramBins);
  return static_cast<float>(std::exp2(kExposureHistogramMinEv + (bin + 0.5) * width));
}

/// Options with the whole adaptation in one frame and no clamping in the tested range.
ExposureOptions immediateAdaptation() {
  ExposureOptions o;
  o.automatic = true;
  o.target = 0.18f;
  o.adaptationRate = 1.0f;
  o.minExposure = 1.0f / 1024.0f;
  o.maxExposure = 1024.0f;
  return o;
}

TEST(Exposure, ConstantLuminanceGetsTheExposureThatMapsItToTheTarget) {
  const ExposureOptions o = immediateAdaptation();
  for (const float L : {0.003f, 0.05f, 0.18f, 0.7f, 12.0f}) {
    const std::vector<float> samples(500, L);
    const float e = adaptExposure(samples, 1.0f, o);
    // The exposure maps L to the target up to the bin quantisation (half a bin, EV).
    EXPECT_NEAR(std::log2(e), std::log2(o.target / L), kHalfBinEv + 1e-4) << "L = " << L;
  }
  for (const int bin : {3, 20, 41, 60}) {
    const float L = binCentreLuminance(bin);
    const float e = adaptExposure(std::vector<float>(100, L), 1.0f, o);
    EXPECT_NEAR(e * L, o.target, 1e-5 * o.target) << "bin " << bin;  // exactly mapped
  }
}

TEST(Exposure, AdaptationIsExponentialInLog2) {
  // log2 E_n - log2 E* = (1 - a)^n (log2 E_0 - log2 E*) for a constant view.
  ExposureOptions o = immediateAdaptation();
  o.adaptationRate = 0.3f;
  const float L = binCentreLuminance(25);
  const std::vector<float> samples(64, L);
  const double logTarget = std::log2(o.target / L);
  const double logStart = std::log2(4.0);
  float e = 4.0f;
  for (int n = 1; n <= 10; ++n) {
    e = adaptExposure(samples, e, o);
    const double expected =
        logTarget + std::pow(1.0 - o.adaptationRate, n) * (logStart - logTarget);
    EXPECT_NEAR(std::log2(e), expected, 1e-4) << "frame " << n;  // EV
  }
}

TEST(Exposure, PercentileSelectsTheLuminanceBelowWhichThatShareLies) {
  ExposureOptions o = immediateAdaptation();
  const float dark = binCentreLuminance(10), bright = binCentreLuminance(50);
  std::vector<float> samples(300, dark);  // 3/4 of the samples dark, 1/4 bright
  samples.insert(samples.end(), 100, bright);
  o.percentile = 0.5f;
  EXPECT_NEAR(adaptExposure(samples, 1.0f, o) * dark, o.target, 1e-5 * o.target);
  o.percentile = 0.9f;
  EXPECT_NEAR(adaptExposure(samples, 1.0f, o) * bright, o.target, 1e-5 * o.target);
}

TEST(Exposure, TargetExposureIsClampedToTheRange) {
  ExposureOptions o = immediateAdaptation();
  o.minExposure = 0.25f;
  o.maxExposure = 4.0f;
  // target / L = 180 and 0.018: beyond the range on either side.
  EXPECT_NEAR(adaptExposure(std::vector<float>(10, 0.001f), 1.0f, o), 4.0f, 1e-5);
  EXPECT_NEAR(adaptExposure(std::vector<float>(10, 10.0f), 1.0f, o), 0.25f, 1e-6);
}

TEST(Exposure, NoPositiveLuminanceKeepsTheExposure) {
  const ExposureOptions o = immediateAdaptation();
  EXPECT_FLOAT_EQ(adaptExposure({}, 2.5f, o), 2.5f);
  EXPECT_FLOAT_EQ(adaptExposure({0.0f, -1.0f, std::nanf("")}, 2.5f, o), 2.5f);
  EXPECT_THROW(adaptExposure({0.18f}, 0.0f, o), PreconditionError);
  ExposureOptions bad = o;
  bad.adaptationRate = 0.0f;
  EXPECT_THROW(adaptExposure({0.18f}, 1.0f, bad), PreconditionError);
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

/// Irradiance at the origin (normal n) from a uniform Lambertian polygon of radiance L:
/// E = L / 2 sum_i gamma_i (n . (v_i x v_i+1) / |v_i x v_i+1|), gamma_i the angle between the
/// unit vectors to consecutive corners (Lambert's polygon formula).
double polygonIrradiance(const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& n,
                         double L) {
  double sum = 0.0;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const Eigen::Vector3d a = corners[i].normalized(),
                          b = corners[(i + 1) % corners.size()].normalized();
    const Eigen::Vector3d c = a.cross(b);
    sum += std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * n.dot(c.normalized());
  }
  return 0.5 * L * std::abs(sum);
}

TEST(Radiometry, RectangularAreaLightMatchesLambertsPolygonFormula) {
  // A Lambertian virtual plane facing the camera at z = 1 m; a 0.6 x 0.4 m rectangle 0.5 m in
  // front of it and 0.2 m off-axis, emitting towards the plane.
  const CameraIntrinsics k = test::smallCamera();
  Renderer renderer(glContext(), k, exactOptions());
  Material m;
  m.baseColor = {0.7f, 0.7f, 0.7f};
  m.reflectance = 0.0f;
  m.roughness = 1.0f;
  RenderScene scene;
  scene.objects = {facingPlane(1.0f, 3.0f, m)};
  scene.environment.source = Environment::Source::Constant;
  Light panel;
  panel.type = Light::Type::Area;
  panel.position = {0.2f, 0.0f, 0.5f};
  panel.direction = {0.0f, 0.0f, 1.0f};  // emits towards +z, the plane
  panel.size = {0.6f, 0.4f};
  panel.intensity = 2.0f;
  panel.shadows = false;
  scene.lights = {panel};
  const RenderOutput out = renderer.render(scene, emptyFrame(k), true);
  // The renderer's rectangle axes: frameAlong(+z) gives x = (y x z) = +x, y = +y.
  const Eigen::Vector3d p = pixelRay(k, 80, 60) / pixelRay(k, 80, 60).z();  // on the plane
  std::vector<Eigen::Vector3d> corners;
  for (const auto& [sx, sy] : {std::pair{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}) {
    corners.push_back(Eigen::Vector3d(0.2 + 0.3 * sx, 0.2 * sy, 0.5) - p);
  }
  const double E = polygonIrradiance(corners, Eigen::Vector3d(0, 0, -1), 2.0);
  const double expected = 0.7 * E / M_PI;
  // The diffuse term is exact (LTC with M^-1 = I, ltc.glsl): 1 % for the half-float target.
  EXPECT_NEAR(out.hdr.at<cv::Vec3f>(60, 80)[0], expected, 0.01 * expected);
}

}  // namespace
}  // namespace geomr
