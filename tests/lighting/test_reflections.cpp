// Screen-space reflections (lighting/src/screen_space_reflections.hpp) against the analytic
// mirror image: a real floor turned into a mirror under a floating virtual sphere.

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"

#include "geomr/lighting/renderer.hpp"
#include "geomr/mesh/mesh.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using test::pixelRay;
using test::raySphere;

// Camera frame (y down): the floor is the plane y = 0.5 m, the red sphere floats above it.
constexpr double kFloorY = 0.5, kRadius = 0.15;
const Eigen::Vector3d kCentre(0.0, kFloorY - kRadius - 0.08, 2.0);

struct MirrorScene {
  RenderScene scene;
  FrameInput frame;
};

/// The floor's material is overridden to a perfect metal mirror of the camera's grey
/// (f0 = 0.216 linear, no diffuse) and the environment is a constant grey: the floor shows the
/// grey probe except where it reflects the red sphere (red without green, lit on every side).
MirrorScene mirrorScene(const CameraIntrinsics& k, float floorRoughness) {
  MirrorScene m;
  auto floor = test::planeFrame(k, {0.0, 1.0, 0.0}, kFloorY);
  m.frame = {floor.color, floor.depth, floor.normals, {}, {}};
  RealMaterial mirror;
  mirror.relight = true;
  mirror.material.baseColor = {1.0f, 1.0f, 1.0f};
  mirror.material.metalness = 1.0f;
  mirror.material.roughness = floorRoughness;
  m.scene.realMaterials = {mirror};
  SceneObject ball;
  ball.mesh = std::make_shared<Mesh>(makeSphere(static_cast<float>(kRadius), 128, 64));
  ball.objectToWorld.block<3, 1>(0, 3) = kCentre.cast<float>();
  ball.material.baseColor = {1.0f, 0.0f, 0.0f};
  ball.material.roughness = 0.8f;
  ball.castsShadows = false;
  m.scene.objects = {ball};
  m.scene.environment.source = Environment::Source::Constant;
  m.scene.environment.radiance = Eigen::Vector3f::Constant(0.5f);  // lights every side
  Light sun;
  sun.intensity = 4.0f;
  sun.direction = Eigen::Vector3f(0.0f, 1.0f, 1.0f).normalized();
  sun.shadows = false;
  m.scene.lights = {sun};
  return m;
}

RenderOptions reflectionOptions() {
  RenderOptions o;
  o.fxaa = false;
  o.ambientOcclusion.enabled = false;
  return o;
}

/// 255 where the floor's mirror shows a part of the sphere the camera sees: the pixel ray meets
/// the floor before any direct view of the sphere, and its mirror image (y -> 2 floorY - y)
/// meets the sphere at a point H facing the camera ((H - C) . H < 0). The underside, which the
/// mirror shows too, is in no G-Buffer: screen-space reflections cannot show it and leave the
/// probe there (docs/design.md section 7).
cv::Mat analyticReflection(const CameraIntrinsics& k) {
  cv::Mat mask = cv::Mat::zeros(k.height, k.width, CV_8UC1);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d d = pixelRay(k, u, v);
      if (d.y() <= 0.0 || raySphere(Eigen::Vector3d::Zero(), d, kCentre, kRadius)) continue;
      const Eigen::Vector3d p = d * (kFloorY / d.y());
      const Eigen::Vector3d r(d.x(), -d.y(), d.z());
      const auto t = raySphere(p, r, kCentre, kRadius);
      if (!t) continue;
      const Eigen::Vector3d h = p + *t * r;
      if ((h - kCentre).dot(h) < 0.0) mask.at<std::uint8_t>(v, u) = 255;
    }
  }
  return mask;
}

/// Floor pixels (not the sphere) whose composite is clearly red.
cv::Mat redFloorPixels(const RenderOutput& out) {
  cv::Mat mask = cv::Mat::zeros(out.image.size(), CV_8UC1);
  for (int v = 0; v < mask.rows; ++v) {
    for (int u = 0; u < mask.cols; ++u) {
      const cv::Vec3b c = out.image.at<cv::Vec3b>(v, u);
      if (out.virtualMask.at<std::uint8_t>(v, u) == 0 && c[0] > 40 && c[0] > 2 * c[1] + 10) {
        mask.at<std::uint8_t>(v, u) = 255;
      }
    }
  }
  return mask;
}

TEST(Reflections, MirrorFloorShowsTheSphereWhereTheMirrorImageIs) {
  const CameraIntrinsics k = test::smallCamera();
  Renderer renderer(test::glContext(), k, reflectionOptions());
  const MirrorScene m = mirrorScene(k, 0.0f);
  const RenderOutput out = renderer.render(m.scene, m.frame, true);
  const cv::Mat expected = analyticReflection(k), got = redFloorPixels(out);
  const int area = cv::countNonZero(expected);
  ASSERT_GT(area, 100);  // the reflection is well inside the image
  // Pixels on either side that disagree, away from the boundary (1 px: silhouette sampling of
  // the sphere mesh and of the reflected hit).
  cv::Mat grown, shrunk;
  cv::dilate(expected, grown, cv::Mat::ones(3, 3, CV_8U));
  cv::erode(expected, shrunk, cv::Mat::ones(3, 3, CV_8U));
  const int missing = cv::countNonZero(shrunk & ~got), extra = cv::countNonZero(got & ~grown);
  EXPECT_LE(missing, area / 50) << "reflected pixels not shown, of " << area;
  EXPECT_LE(extra, area / 50) << "red pixels outside the mirror image, of " << area;
  // The mirror image's centre, pixels.
  const cv::Moments a = cv::moments(expected, true), b = cv::moments(got, true);
  ASSERT_GT(b.m00, 0.0);
  EXPECT_NEAR(b.m10 / b.m00, a.m10 / a.m00, 1.0);
  EXPECT_NEAR(b.m01 / b.m00, a.m01 / a.m00, 1.0);
}

TEST(Reflections, DisabledOrRoughMirrorsShowOnlyTheProbe) {
  const CameraIntrinsics k = test::smallCamera();
  RenderOptions off = reflectionOptions();
  off.reflections.enabled = false;
  Renderer withoutReflections(test::glContext(), k, off);
  const MirrorScene mirror = mirrorScene(k, 0.0f);
  EXPECT_EQ(
      cv::countNonZero(redFloorPixels(withoutReflections.render(mirror.scene, mirror.frame, true))),
      0);
  Renderer renderer(test::glContext(), k, reflectionOptions());
  const MirrorScene rough = mirrorScene(k, 0.9f);  // above maxRoughness 0.6
  EXPECT_EQ(cv::countNonZero(redFloorPixels(renderer.render(rough.scene, rough.frame, true))), 0);
}

TEST(Reflections, BadOptionsAreRejected) {
  RenderOptions o;
  o.reflections.maxSteps = 2;
  EXPECT_THROW(o.validate(), PreconditionError);
  o = RenderOptions{};
  o.reflections.thickness = 0.0f;
  EXPECT_THROW(o.validate(), PreconditionError);
}

}  // namespace
}  // namespace geomr
