// Point-light shadows (cube shadow maps, PCF) across worlds against geometry: the shadow disc of
// a sphere under a point light above its centre (R = H tan(asin(r / (H - h)))), a shadow whose
// boundary crosses a cube-face edge against exact ray-sphere shadow tests, a real caster
// shadowing a virtual object (and its shadow on the real wall not applied twice), a manipulated
// real bump's shadow against ray marching, the shared limit of four shadowed lights, and a point
// light without shadows.

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "geomr/lighting/renderer.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using test::glContext;
using test::pixelRay;
using test::raySphere;

constexpr int kWidth = 160, kHeight = 120;
constexpr double kPlaneZ = 1.6;  // the real wall: the plane z = 1.6 m, facing the camera

RenderOptions smallOptions() {
  RenderOptions o;
  o.shadowMapSize = 512;  // cube faces of 256 texels
  o.burleyDiffuse = false;
  o.fxaa = false;
  return o;
}

FrameInput frameOf(const test::PlaneFrame& f, const cv::Mat& depth) {
  return {f.color, depth, f.normals, {}, {}};
}

RenderScene sphereUnderPointLight(const Eigen::Vector3d& centre, double radius,
                                  const Eigen::Vector3d& light) {
  RenderScene s;
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(static_cast<float>(radius), 128, 64));
  ball.objectToWorld.block<3, 1>(0, 3) = centre.cast<float>();
  s.objects = {ball};
  Light bulb;
  bulb.type = Light::Type::Point;
  bulb.intensity = 1.0f;
  bulb.position = light.cast<float>();
  bulb.range = 10.0f;
  s.lights = {bulb};
  s.environment.source = Environment::Source::Constant;  // black: the ratio is the visibility
  return s;
}

/// Agreement of the shadow AOV with an exact shadow test of the real surface points of `depth`
/// (metres; pixels of depth 0 are left out), over real pixels the virtual object does not cover.
/// Distances to the exact boundary are image pixels, found by searching the 21 x 21 neighbourhood
/// of each pixel for the nearest pixel centre of the other exact class (the boundary lies half a
/// pixel before it).
struct BoundaryCheck {
  int expectedShadow = 0, checked = 0;
  int wrongInside = 0;    ///< exactly shadowed >= 2 px inside, AOV > 10 %
  int wrongOutside = 0;   ///< exactly lit >= 2 px outside, AOV < 90 %
  double maxError = 0.0;  ///< px: largest distance to the boundary of a pixel classified wrong
};

constexpr std::uint8_t kLeftOut = 2;

template <class Shadowed>
BoundaryCheck checkBoundary(const CameraIntrinsics& k, const cv::Mat& depth,
                            const RenderOutput& out, Shadowed&& shadowed) {
  cv::Mat exact(k.height, k.width, CV_8UC1);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d ray = pixelRay(k, u, v);
      const float z = depth.at<float>(v, u);
      exact.at<std::uint8_t>(v, u) = !(z > 0.0f) ? kLeftOut : shadowed(ray * (z / ray.z())) ? 1 : 0;
    }
  }
  auto distanceToOther = [&](int u, int v) {
    double best = 1e9;
    for (int dv = -10; dv <= 10; ++dv) {
      for (int du = -10; du <= 10; ++du) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= k.width || vv >= k.height) continue;
        const std::uint8_t other = exact.at<std::uint8_t>(vv, uu);
        if (other != kLeftOut && other != exact.at<std::uint8_t>(v, u)) {
          best = std::min(best, std::hypot(du, dv) - 0.5);  // the boundary lies between them
        }
      }
    }
    return best;
  };
  BoundaryCheck c;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      if (out.virtualMask.at<std::uint8_t>(v, u) || exact.at<std::uint8_t>(v, u) == kLeftOut) {
        continue;
      }
      ++c.checked;
      const bool expected = exact.at<std::uint8_t>(v, u) != 0;
      const int aov = out.shadow.at<std::uint8_t>(v, u);
      c.expectedShadow += expected;
      const double d = distanceToOther(u, v);
      if (d >= 2.0 && expected && aov > 26) ++c.wrongInside;
      if (d >= 2.0 && !expected && aov < 229) ++c.wrongOutside;
      if (expected != (aov < 128)) c.maxError = std::max(c.maxError, d);
    }
  }
  return c;
}

TEST(PointShadows, SphereUnderALightAboveItsCentreCastsTheAnalyticDisc) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  const test::PlaneFrame wall = test::planeFrame(k, {0, 0, 1}, kPlaneZ, {150, 140, 130});
  // Heights above the plane, along its normal (-z, towards the camera), over the foot point.
  const double H = 0.6, h = 0.25, r = 0.15;
  const Eigen::Vector3d foot(0.2, 0.1, kPlaneZ), up(0, 0, -1);
  const double R = H * std::tan(std::asin(r / (H - h)));  // 0.2846 m: 24.6 px on the plane
  Renderer renderer(glContext(), k, smallOptions());
  const RenderOutput out = renderer.render(sphereUnderPointLight(foot + h * up, r, foot + H * up),
                                           frameOf(wall, wall.depth), true);

  const double pxPerMetre = k.fx / kPlaneZ;
  int inside = 0, outside = 0, wrongInside = 0, wrongOutside = 0;
  double maxError = 0.0;  // px, of pixels on the wrong side of the 50 % level
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      if (out.virtualMask.at<std::uint8_t>(v, u)) continue;
      const Eigen::Vector3d ray = pixelRay(k, u, v);
      const Eigen::Vector3d p = ray * (kPlaneZ / ray.z());
      const double e = ((p - foot).norm() - R) * pxPerMetre;  // signed px from the boundary
      const int aov = out.shadow.at<std::uint8_t>(v, u);
      if (e < -2.0) {
        ++inside;
        wrongInside += aov > 26;  // shadowed: below 10 % of the light
      } else if (e > 2.0) {
        ++outside;
        wrongOutside += aov < 229;  // lit: above 90 %
      }
      if ((e < 0.0) != (aov < 128)) maxError = std::max(maxError, std::abs(e));
    }
  }
  ASSERT_GT(inside, 300) << "too little of the disc is visible beside the sphere";
  ASSERT_GT(outside, 10000);
  EXPECT_EQ(wrongInside, 0) << "of " << inside << " pixels more than 2 px inside R";
  EXPECT_EQ(wrongOutside, 0) << "of " << outside << " pixels more than 2 px outside R";
  EXPECT_LE(maxError, 1.0) << "px: the 50 % level of the shadow AOV against the disc of radius R";
  // Differential rendering: lit real pixels keep the camera colour, the umbra is the camera
  // colour times the ratio 0 (no ambient light).
  const int uFoot = static_cast<int>(std::lround(k.cx + k.fx * foot.x() / kPlaneZ));
  const int vFoot = static_cast<int>(std::lround(k.cy + k.fy * foot.y() / kPlaneZ));
  const int ringPx = static_cast<int>(std::lround(R * pxPerMetre - 4.0));
  EXPECT_NEAR(out.image.at<cv::Vec3b>(vFoot, uFoot - ringPx)[0], 0, 2);
  EXPECT_NEAR(out.image.at<cv::Vec3b>(5, 5)[0], 150, 1);
  EXPECT_NEAR(out.image.at<cv::Vec3b>(5, 5)[2], 130, 1);
  RecordProperty("boundary_error_px", std::to_string(maxError));
}

TEST(PointShadows, ShadowAcrossTwoCubeFacesHasNoSeam) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  // The sphere lies along a = (1, 0, 1) / sqrt(2) from the light: the edge between the +X and
  // +Z faces of its cubes. The real wall faces the light across that axis, 0.85 m from it
  // (n . p = n . (light + 0.85 a) with n = a), so the shadow is a disc of radius
  // 0.85 tan(asin(0.1 / 0.35)) = 0.25 m on it, cut in half by the face edge (the image column
  // of the axis' foot, ~101), seen by the camera at 45 degrees.
  const Eigen::Vector3d light(-0.35, 0.0, 1.0), axis = Eigen::Vector3d(1, 0, 1).normalized();
  const Eigen::Vector3d centre = light + 0.35 * axis;
  const double r = 0.1;
  const test::PlaneFrame wall =
      test::planeFrame(k, axis, axis.dot(light + 0.85 * axis), {150, 140, 130});
  Renderer renderer(glContext(), k, smallOptions());
  const RenderOutput out =
      renderer.render(sphereUnderPointLight(centre, r, light), frameOf(wall, wall.depth), true);
  int plusX = 0, plusZ = 0;
  const BoundaryCheck c = checkBoundary(k, wall.depth, out, [&](const Eigen::Vector3d& p) {
    const bool s = raySphere(p, (light - p).normalized(), centre, r).has_value();
    const Eigen::Vector3d d = p - light;
    if (s) (d.x() > d.z() ? plusX : plusZ) += 1;
    return s;
  });
  ASSERT_GT(plusX, 200) << "shadow pixels seen from the light's +X face";
  ASSERT_GT(plusZ, 200) << "shadow pixels seen from the light's +Z face";
  EXPECT_EQ(c.wrongInside, 0);
  EXPECT_EQ(c.wrongOutside, 0);
  EXPECT_LE(c.maxError, 1.0) << "px from the exact boundary";
  RecordProperty("boundary_error_px", std::to_string(c.maxError));
}

TEST(PointShadows, RealBoxShadowsAVirtualObjectAndItsOwnShadowIsNotAppliedAgain) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  const test::PlaneFrame wall = test::planeFrame(k, {0, 0, 1}, 2.0, {150, 140, 130});
  // Light in front and to the left of the ball; the front face of a real box at z = 1 m,
  // x/z in (-0.6, -0.15), |y/z| < 0.3, lies across every ray from the ball to the light (they
  // cross z = 1 m within 0.11 m of x = -0.3 m) and does not hide the ball from the camera.
  const Eigen::Vector3d light(-0.8, 0.0, 0.5), centre(0.2, 0.0, 1.5);
  const double r = 0.15;
  RenderScene scene = sphereUnderPointLight(centre, r, light);
  scene.lights[0].intensity = 3.0f;
  cv::Mat boxed = wall.depth.clone();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const double x = (u - k.cx) / k.fx, y = (v - k.cy) / k.fy;
      if (x > -0.6 && x < -0.15 && std::abs(y) < 0.3) boxed.at<float>(v, u) = 1.0f;
    }
  }
  Renderer renderer(glContext(), k, smallOptions());
  const RenderOutput open = renderer.render(scene, frameOf(wall, wall.depth), true);
  const RenderOutput blocked = renderer.render(scene, frameOf(wall, boxed), true);
  double litOpen = 0.0, litBlocked = 0.0;
  int ball = 0, wallShadowOpen = 0, wallShadowBlocked = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const bool inOpen = open.virtualMask.at<std::uint8_t>(v, u) != 0;
      if (inOpen && blocked.virtualMask.at<std::uint8_t>(v, u)) {
        litOpen += cv::sum(open.hdr.at<cv::Vec3f>(v, u))[0];
        litBlocked += cv::sum(blocked.hdr.at<cv::Vec3f>(v, u))[0];
        ++ball;
      }
      if (inOpen || std::abs(boxed.at<float>(v, u) - 2.0f) > 1e-3f) continue;  // wall pixels
      wallShadowOpen += open.shadow.at<std::uint8_t>(v, u) < 128;
      wallShadowBlocked += blocked.shadow.at<std::uint8_t>(v, u) < 250;
    }
  }
  ASSERT_GT(ball, 300);
  EXPECT_GT(litOpen, 0.2 * ball);  // E = 3 / 1.41^2 = 1.5 at the ball's lit side
  EXPECT_LT(litBlocked, 0.05 * litOpen) << "the real box must shadow the virtual ball";
  // Open: the ball's shadow darkens the real wall (around x = 0.7 m, image column ~128).
  EXPECT_GT(wallShadowOpen, 50);
  // Blocked: the ball sits in the box's shadow, so is its shadow on the wall, and the box's
  // own shadow there is already in the camera image: every wall pixel keeps ratio 1.
  EXPECT_EQ(wallShadowBlocked, 0);
}

TEST(PointShadows, ManipulatedRealBumpCastsItsShadowOnTheRealWall) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  const test::PlaneFrame wall = test::planeFrame(k, {0, 0, 1}, kPlaneZ, {150, 140, 130});
  // A cosine bump (h = H (1 + cos(pi rho / R)) / 2) on the wall, a point light 0.3 m off the
  // wall and 0.6 m to its left: the bump's shadow reaches ~0.3 m right of its centre.
  const double H = 0.1, R = 0.12;
  const Eigen::Vector3d centre(0.0, 0.0, kPlaneZ), up(0, 0, -1), light(-0.6, 0.0, kPlaneZ - 0.3);
  Manipulation bump;
  bump.field.centre = centre.cast<float>();
  bump.field.up = up.cast<float>();
  bump.field.radius = static_cast<float>(R);
  bump.field.height = static_cast<float>(H);
  RenderScene scene;
  scene.manipulations = {bump};
  Light bulb;
  bulb.type = Light::Type::Point;
  bulb.position = light.cast<float>();
  scene.lights = {bulb};
  scene.environment.source = Environment::Source::Constant;
  // The shadow's tip is lit at 72 degrees from the wall's normal, where the receivers' normal
  // offset (2.4 texels x distance there) shifts the boundary by offset x tan(72 deg): 4.6 px
  // with faces of 256 texels, 1.2 px with faces of 1024.
  RenderOptions o = smallOptions();
  o.shadowMapSize = 2048;
  Renderer renderer(glContext(), k, o);
  const RenderOutput out = renderer.render(scene, frameOf(wall, wall.depth), true);
  // Exact: march the segment from a wall point outside the footprint to the light.
  cv::Mat flat = wall.depth.clone();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d ray = pixelRay(k, u, v);
      const Eigen::Vector3d p = ray * (kPlaneZ / ray.z());
      if ((p - centre).norm() < R + 0.01) flat.at<float>(v, u) = 0.0f;  // the bump: left out
    }
  }
  int shadowPixels = 0;
  const BoundaryCheck c = checkBoundary(k, flat, out, [&](const Eigen::Vector3d& p) {
    for (int s = 1; s < 2000; ++s) {
      const Eigen::Vector3d q = p + (light - p) * (s / 2000.0);
      const double height = (q - centre).dot(up);
      const double rho = (q - centre - height * up).norm();
      if (rho < R && height < 0.5 * H * (1.0 + std::cos(M_PI * rho / R))) {
        ++shadowPixels;
        return true;
      }
    }
    return false;
  });
  ASSERT_GT(shadowPixels, 100);
  EXPECT_EQ(c.wrongInside, 0);
  EXPECT_EQ(c.wrongOutside, 0);
  EXPECT_LE(c.maxError, 1.5) << "px from the exact boundary";
  RecordProperty("boundary_error_px", std::to_string(c.maxError));
}

TEST(PointShadows, PointLightsShareTheLimitOfFourShadowedLights) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  const test::PlaneFrame wall = test::planeFrame(k, {0, 0, 1}, kPlaneZ, {150, 140, 130});
  const Eigen::Vector3d foot(0.2, 0.1, kPlaneZ), up(0, 0, -1);
  RenderScene scene = sphereUnderPointLight(foot + 0.25 * up, 0.15, foot + 0.6 * up);
  // Spot lights at the camera facing away from the scene: they light nothing, but cast shadows.
  Light away;
  away.type = Light::Type::Spot;
  away.direction = {0.0f, 0.0f, -1.0f};
  Renderer renderer(glContext(), k, smallOptions());
  for (int spots : {3, 4}) {
    RenderScene s = scene;
    s.lights.insert(s.lights.begin(), static_cast<std::size_t>(spots), away);
    const RenderOutput out = renderer.render(s, frameOf(wall, wall.depth), true);
    const int shadowed = cv::countNonZero(out.shadow < 128);
    if (spots == 3) EXPECT_GT(shadowed, 300) << "the 4th shadowed light casts its shadow";
    if (spots == 4) EXPECT_EQ(shadowed, 0) << "a 5th shadowed light casts none";
  }
}

TEST(PointShadows, PointLightWithoutShadowsLightsTheUmbraFully) {
  const CameraIntrinsics k = test::smallCamera(kWidth, kHeight);
  const test::PlaneFrame wall = test::planeFrame(k, {0, 0, 1}, kPlaneZ, {150, 140, 130});
  const Eigen::Vector3d foot(0.2, 0.1, kPlaneZ), up(0, 0, -1);
  RenderScene scene = sphereUnderPointLight(foot + 0.25 * up, 0.15, foot + 0.6 * up);
  scene.lights[0].shadows = false;
  Material white;
  white.baseColor = {1.0f, 1.0f, 1.0f};
  white.reflectance = 0.0f;
  white.roughness = 1.0f;
  scene.objects[0].material = white;
  Renderer renderer(glContext(), k, smallOptions());
  const RenderOutput out = renderer.render(scene, frameOf(wall, wall.depth), true);
  EXPECT_EQ(cv::countNonZero(out.shadow < 255), 0) << "no pixel of the wall is shadowed";
  // The ball's lowest visible point facing the light: its top (towards the light) is hidden
  // from the camera, so check the lit radiance of a white Lambertian at the pixel of the
  // ball's centre against E / pi with E = I cos / d^2 (window ~1 at 10 m range).
  const int u = static_cast<int>(std::lround(k.cx + k.fx * foot.x() / (kPlaneZ - 0.25)));
  const int v = static_cast<int>(std::lround(k.cy + k.fy * foot.y() / (kPlaneZ - 0.25)));
  const Eigen::Vector3d ray = pixelRay(k, u, v), centre = foot + 0.25 * up;
  const auto t = raySphere(Eigen::Vector3d::Zero(), ray, centre, 0.15);
  ASSERT_TRUE(t.has_value());
  const Eigen::Vector3d p = ray * *t, n = (p - centre).normalized();
  const Eigen::Vector3d toLight = foot + 0.6 * up - p;
  const double d2 = toLight.squaredNorm();
  const double window = std::pow(1.0 - std::pow(d2 / 100.0, 2), 2);
  const double expected = std::max(0.0, n.dot(toLight.normalized())) / d2 * window / M_PI;
  ASSERT_GT(expected, 0.1);
  EXPECT_NEAR(out.hdr.at<cv::Vec3f>(v, u)[0], expected, 0.02 * expected);
  // The same light with shadows darkens the disc under the ball, and leaves the ball's lit
  // side as it was (no self-shadowing acne; only the terminator may lose a little to PCF).
  scene.lights[0].shadows = true;
  const RenderOutput shadowed = renderer.render(scene, frameOf(wall, wall.depth), true);
  EXPECT_GT(cv::countNonZero(shadowed.shadow < 128), 300);
  double ballWithout = 0.0, ballWith = 0.0;
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      if (!out.virtualMask.at<std::uint8_t>(y, x)) continue;
      ballWithout += out.hdr.at<cv::Vec3f>(y, x)[0];
      ballWith += shadowed.hdr.at<cv::Vec3f>(y, x)[0];
    }
  }
  EXPECT_GT(ballWith, 0.98 * ballWithout);
}

}  // namespace
}  // namespace geomr
