// Ground-truth-based ambient occlusion (docs/design.md section 7) against references from geometry:
// the closed-form cosine-weighted visibility of a sphere over a plane, a Monte Carlo ray-traced
// reference of the same radius-limited definition, and the differential rule (real pixels that no
// virtual object is near keep the camera colour).

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/lighting/renderer.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using test::glContext;
using test::pixelRay;
using test::raySphere;

/// Distance along unit ray (o, d) to the nearest occluder, if any.
using Occluder =
    std::function<std::optional<double>(const Eigen::Vector3d&, const Eigen::Vector3d&)>;

/// Cosine-weighted visibility of the hemisphere around unit normal n at p: the share of
/// cosine-distributed rays that meet no occluder within `radius` metres (the definition the
/// renderer approximates). Stratified over `n x n` cells, one jittered ray per cell.
double monteCarloVisibility(const Eigen::Vector3d& p, const Eigen::Vector3d& normal, double radius,
                            const Occluder& occluder, int n = 160) {
  const Eigen::Vector3d a =
      std::abs(normal.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d t = a.cross(normal).normalized(), b = normal.cross(t);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int visible = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      // Malley's method: uniform on the disk, lifted to the hemisphere.
      const double r = std::sqrt((i + u01(rng)) / n), phi = 2.0 * M_PI * (j + u01(rng)) / n;
      const Eigen::Vector3d d =
          r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(1.0 - r * r) * normal;
      const auto hit = occluder(p + 1e-6 * normal, d);
      if (!hit || *hit > radius) ++visible;
    }
  }
  return static_cast<double>(visible) / (static_cast<double>(n) * n);
}

/// Ray distance to the plane {q : n.q = offset}, in front of the origin only.
std::optional<double> rayPlane(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                               const Eigen::Vector3d& n, double offset) {
  const double denom = n.dot(d);
  if (std::abs(denom) < 1e-12) return std::nullopt;
  const double t = (offset - n.dot(o)) / denom;
  if (t <= 0.0) return std::nullopt;
  return t;
}

/// A scene seen by a camera pitched down by `pitch` (radians) at height `height` over a floor:
/// `up` and `forward` (horizontal, away from the camera) in the camera frame.
struct Stage {
  Eigen::Vector3d up, forward, right;
  double height;
  Stage(double pitch, double h)
      : up(0.0, -std::cos(pitch), -std::sin(pitch)),
        forward(0.0, -std::sin(pitch), std::cos(pitch)),
        right(1.0, 0.0, 0.0),
        height(h) {}
  /// Camera-frame point at `x` right, `y` up from the floor, `z` forward.
  Eigen::Vector3d at(double x, double y, double z) const {
    return x * right + (y - height) * up + z * forward;
  }
  /// Object frame (x right, y up, z forward) to camera frame, a rotation (det +1).
  Eigen::Matrix4f objectToCamera(const Eigen::Vector3d& centre) const {
    Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
    m.block<3, 1>(0, 0) = (-right).cast<float>();
    m.block<3, 1>(0, 1) = up.cast<float>();
    m.block<3, 1>(0, 2) = forward.cast<float>();
    m.block<3, 1>(0, 3) = centre.cast<float>();
    return m;
  }
};

/// The real frame of several planes {n.p = offset} (nearest hit per pixel) with a random
/// texture, so that any change of a real pixel shows.
test::PlaneFrame realPlanes(const CameraIntrinsics& k,
                            const std::vector<std::pair<Eigen::Vector3d, double>>& planes) {
  test::PlaneFrame f = test::planeFrame(k, planes[0].first, planes[0].second);
  for (std::size_t i = 1; i < planes.size(); ++i) {
    const test::PlaneFrame g = test::planeFrame(k, planes[i].first, planes[i].second);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const float z = g.depth.at<float>(v, u), z0 = f.depth.at<float>(v, u);
        if (z > 0.0f && (z0 <= 0.0f || z < z0)) {
          f.depth.at<float>(v, u) = z;
          f.normals.at<cv::Vec3f>(v, u) = g.normals.at<cv::Vec3f>(v, u);
        }
      }
  }
  cv::RNG rng(3);
  rng.fill(f.color, cv::RNG::UNIFORM, 20, 236);
  return f;
}

RenderOptions aoOptions(double radius) {
  RenderOptions o;
  o.fxaa = false;
  o.ambientOcclusion.radius = static_cast<float>(radius);
  o.ambientOcclusion.directions = 8;
  o.ambientOcclusion.steps = 16;
  return o;
}

RenderScene ambientOnlyScene() {
  RenderScene scene;
  scene.environment.source = Environment::Source::Constant;
  scene.environment.radiance = {0.6f, 0.6f, 0.6f};
  return scene;
}

SceneObject object(const Mesh& mesh, const Eigen::Matrix4f& objectToCamera) {
  SceneObject o;
  o.mesh = std::make_shared<Mesh>(mesh);
  o.objectToWorld = objectToCamera;  // FrameInput::cameraToWorld is the identity
  return o;
}

// A virtual sphere of radius r, centre at height d over a real floor: the cosine-weighted
// visibility of a floor point is 1 - (r / L)^2 cos(theta), L the distance to the centre and
// theta its angle from the normal (the form factor of a sphere wholly above the tangent plane),
// 1 - (r / d)^2 directly below. Checked at every floor pixel with the sphere inside the AO radius
// (L + r <= R) and not within 2 px of the sphere's silhouette.
std::string resolutionName(const ::testing::TestParamInfo<bool>& i) {
  return i.param ? "HalfResolution" : "FullResolution";
}

// At half resolution (the default) and at full resolution.
class SphereOverRealFloor : public ::testing::TestWithParam<bool> {};

TEST_P(SphereOverRealFloor, AoMatchesTheClosedForm) {
  const CameraIntrinsics k = test::smallCamera();
  const Stage stage(M_PI / 4.0, 0.7);
  const double r = 0.1, d = 0.2, radius = 0.4;
  const Eigen::Vector3d foot = stage.at(0.0, 0.0, 0.7), centre = foot + d * stage.up;
  test::PlaneFrame floor = realPlanes(k, {{stage.up, -stage.height}});
  RenderScene scene = ambientOnlyScene();
  scene.objects = {object(makeSphere(static_cast<float>(r)), stage.objectToCamera(centre))};
  RenderOptions options = aoOptions(radius);
  options.ambientOcclusion.halfResolution = GetParam();
  Renderer renderer(glContext(), k, options);
  const RenderOutput out =
      renderer.render(scene, {floor.color, floor.depth, floor.normals, {}, {}}, true);
  ASSERT_EQ(out.ao.type(), CV_32FC1);

  // The reference itself: Monte Carlo against the closed form directly below.
  const Occluder sphere = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& dir) {
    return raySphere(o, dir, centre, r);
  };
  EXPECT_NEAR(monteCarloVisibility(foot, stage.up, radius, sphere), 1.0 - (r / d) * (r / d), 0.005);

  const cv::Mat silhouette = test::dilate(out.virtualMask, 2);
  double worst = 0.0, worstBelow = 0.0, minAo = 1.0;
  int checked = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      if (silhouette.at<std::uint8_t>(v, u)) continue;
      const Eigen::Vector3d p =
          floor.depth.at<float>(v, u) * pixelRay(k, u, v) / pixelRay(k, u, v).z();
      const Eigen::Vector3d toCentre = centre - p;
      const double l = toCentre.norm();
      if (l + r > radius) continue;
      const double cosTheta = toCentre.dot(stage.up) / l;
      ASSERT_GT(cosTheta * l, r);  // wholly above the tangent plane
      const double expected = 1.0 - (r / l) * (r / l) * cosTheta;
      const double err = std::abs(out.ao.at<float>(v, u) - expected);
      worst = std::max(worst, err);
      minAo = std::min(minAo, static_cast<double>(out.ao.at<float>(v, u)));
      if ((p - foot).norm() < 0.01) worstBelow = std::max(worstBelow, err);
      ++checked;
    }
  }
  EXPECT_GT(checked, 300);
  // Tolerance 0.05 (of visibility, 0..1): slices and steps are finite (8 x 2 x 16 samples), the
  // virtual occlusion is kept in 64 sectors per slice, and the upsample mixes neighbours up to
  // 3 px away.
  EXPECT_LT(worst, 0.05) << checked << " pixels";
  EXPECT_LT(worstBelow, 0.05);
  EXPECT_LT(minAo, 0.8);  // the occlusion is there at all
  RecordProperty("worst_error", std::to_string(worst));
  RecordProperty("worst_error_below_centre", std::to_string(worstBelow));
}

INSTANTIATE_TEST_SUITE_P(AmbientOcclusion, SphereOverRealFloor, ::testing::Values(true, false),
                         resolutionName);

// Real geometry occluding real geometry (a floor meeting a wall) is already in the camera image:
// with no virtual object within the AO radius a real pixel keeps its camera colour, with a light
// (and shadows) as well as the ambient term.
TEST(AmbientOcclusion, RealPixelsFarFromVirtualObjectsKeepTheCameraColour) {
  const CameraIntrinsics k = test::smallCamera();
  const Stage stage(0.35, 0.6);
  const double radius = 0.3, r = 0.08;
  test::PlaneFrame corner = realPlanes(k, {{stage.up, -stage.height}, {-stage.forward, -1.3}});
  RenderScene scene = ambientOnlyScene();
  const Eigen::Vector3d centre = stage.at(-0.45, r, 0.9);
  scene.objects = {object(makeSphere(static_cast<float>(r)), stage.objectToCamera(centre))};
  Light sun;
  sun.intensity = 2.0f;
  sun.direction = (-stage.up + 0.3 * stage.right).normalized().cast<float>();
  scene.lights = {sun};
  RenderOptions o = aoOptions(radius);
  o.fxaa = true;
  Renderer renderer(glContext(), k, o);
  const RenderOutput out =
      renderer.render(scene, {corner.color, corner.depth, corner.normals, {}, {}}, true);
  const cv::Mat nearVirtual = test::dilate(out.virtualMask, 4);
  int checked = 0, worst = 0, aoNotOne = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d p =
          corner.depth.at<float>(v, u) * pixelRay(k, u, v) / pixelRay(k, u, v).z();
      // Away from the sphere's reach: the AO radius, plus the 2 cm an open virtual surface counts
      // as thick and the upsample's 4 px (< 4.5 cm here), and out of its shadow (PCF blurs the
      // edge by under 3 cm).
      const bool shadowed =
          raySphere(p, (-sun.direction).cast<double>(), centre, r + 0.03).has_value();
      if (nearVirtual.at<std::uint8_t>(v, u) || shadowed ||
          (p - centre).norm() < radius + r + 0.065) {
        continue;
      }
      const cv::Vec3b a = out.image.at<cv::Vec3b>(v, u), b = corner.color.at<cv::Vec3b>(v, u);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(a[c] - b[c]));
      if (std::abs(out.ao.at<float>(v, u) - 1.0f) > 1e-6f) ++aoNotOne;
      ++checked;
    }
  }
  EXPECT_GT(checked, k.width * k.height / 2);
  EXPECT_LE(worst, 1) << "of 255";
  EXPECT_EQ(aoNotOne, 0);
  // The sphere does darken the floor around it.
  double nearSum = 0.0;
  int nearCount = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d p =
          corner.depth.at<float>(v, u) * pixelRay(k, u, v) / pixelRay(k, u, v).z();
      if (!out.virtualMask.at<std::uint8_t>(v, u) && (p - (centre - r * stage.up)).norm() < 0.05) {
        nearSum += out.ao.at<float>(v, u);
        ++nearCount;
      }
    }
  ASSERT_GT(nearCount, 0);
  EXPECT_LT(nearSum / nearCount, 0.8);
}

// A virtual box standing in front of a real wall: its top face is occluded by the wall, as a
// Monte Carlo ray-traced reference against the wall plane says (radius-limited, rays upwards
// never meet the floor or the box).
class RealWallOverVirtualBox : public ::testing::TestWithParam<bool> {};

TEST_P(RealWallOverVirtualBox, OccludesItsTopFace) {
  const CameraIntrinsics k = test::smallCamera();
  const Stage stage(0.45, 0.6);
  const double radius = 0.25, wall = 1.0, gap = 0.03;
  const Eigen::Vector3d size(0.3, 0.15, 0.2);
  test::PlaneFrame corner = realPlanes(k, {{stage.up, -stage.height}, {-stage.forward, -wall}});
  RenderScene scene = ambientOnlyScene();
  const Eigen::Vector3d centre = stage.at(0.0, 0.5 * size.y(), wall - gap - 0.5 * size.z());
  scene.objects = {object(makeBox(size.cast<float>()), stage.objectToCamera(centre))};
  RenderOptions options = aoOptions(radius);
  options.ambientOcclusion.halfResolution = GetParam();
  Renderer renderer(glContext(), k, options);
  const RenderOutput out =
      renderer.render(scene, {corner.color, corner.depth, corner.normals, {}, {}}, true);
  const Occluder wallPlane = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& dir) {
    return rayPlane(o, dir, stage.forward, wall);
  };
  const cv::Mat edges = test::dilate(test::maskEdges(out.virtualMask), 2);
  double worst = 0.0, minAo = 1.0;
  int checked = 0;
  for (int v = 0; v < k.height; v += 2) {
    for (int u = 0; u < k.width; u += 2) {
      if (!out.virtualMask.at<std::uint8_t>(v, u) || edges.at<std::uint8_t>(v, u)) continue;
      const Eigen::Vector3d p =
          out.depth.at<float>(v, u) * pixelRay(k, u, v) / pixelRay(k, u, v).z();
      const double heightAbove = stage.up.dot(p) + stage.height;
      if (std::abs(heightAbove - size.y()) > 0.002) continue;  // the top face only
      const double expected = monteCarloVisibility(p, stage.up, radius, wallPlane, 64);
      const double got = out.ao.at<float>(v, u);
      worst = std::max(worst, std::abs(got - expected));
      minAo = std::min(minAo, got);
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
  // Tolerance 0.05 as above; the Monte Carlo reference (64^2 stratified rays) adds < 0.01.
  EXPECT_LT(worst, 0.05) << checked << " pixels";
  EXPECT_LT(minAo, 0.9);  // the wall's occlusion is there at all
  RecordProperty("worst_error", std::to_string(worst));
}

INSTANTIATE_TEST_SUITE_P(AmbientOcclusion, RealWallOverVirtualBox, ::testing::Values(true, false),
                         resolutionName);

TEST(AmbientOcclusion, OptionsOutOfRangeAreRejected) {
  AmbientOcclusionOptions o;
  EXPECT_NO_THROW(o.validate());
  o.radius = 0.0f;
  EXPECT_THROW(o.validate(), PreconditionError);
  o = {};
  o.directions = 0;
  EXPECT_THROW(o.validate(), PreconditionError);
  o = {};
  o.steps = 33;
  EXPECT_THROW(o.validate(), PreconditionError);
  o = {};
  o.intensity = 1.5f;
  EXPECT_THROW(o.validate(), PreconditionError);
  RenderOptions r;
  r.ambientOcclusion.radius = -1.0f;
  EXPECT_THROW(r.validate(), PreconditionError);
}

}  // namespace
}  // namespace geomr
