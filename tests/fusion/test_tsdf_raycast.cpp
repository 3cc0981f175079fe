// TsdfVolume::rayCast() against analytic geometry: volumes fused from exact depth of a sphere and a
// plane, ray cast from new views at full and reduced resolution. Expected depths and normals come
// from the geometry (ray-sphere and ray-plane intersection), not from the code.

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "analytic_depth.hpp"
#include "geomr/fusion/tsdf_volume.hpp"

namespace geomr {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kVoxel = 0.01, kTrunc = 0.04;

CameraIntrinsics kinect() { return CameraIntrinsics::fromFocal(640, 480, 525, 525, 319.5, 239.5); }

using test::lookAt;

/// The analytic surface: ray parameter of the first hit of origin + t * dir (t > 0) and the
/// outward unit normal at a surface point.
struct Surface {
  std::function<std::optional<double>(const Eigen::Vector3d&, const Eigen::Vector3d&)> hit;
  std::function<double(const Eigen::Vector3d&)> distance;  ///< signed, metres, + outside
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> normal;
};

Surface sphere(const Eigen::Vector3d& c, double r) {
  return {test::sphereHit(c, r), [c, r](const Eigen::Vector3d& p) { return (p - c).norm() - r; },
          [c](const Eigen::Vector3d& p) { return Eigen::Vector3d((p - c).normalized()); }};
}

/// The plane n . x = offset, seen from the side n points to.
Surface plane(const Eigen::Vector3d& n, double offset) {
  return {test::planeHit(n, offset),
          [n, offset](const Eigen::Vector3d& p) { return n.dot(p) - offset; },
          [n](const Eigen::Vector3d&) { return n; }};
}

/// Exact depth of `s` seen by the camera (test::renderDepth).
cv::Mat render(const Surface& s, const CameraIntrinsics& k, const RigidTransform& pose) {
  return test::renderDepth(s.hit, k, pose);
}

std::unique_ptr<TsdfVolume> fuse(const Surface& s, const std::vector<RigidTransform>& views) {
  TsdfVolumeOptions o;
  o.voxelSize = kVoxel;
  o.truncation = kTrunc;
  o.color = false;
  auto volume = std::make_unique<TsdfVolume>(o);
  for (const RigidTransform& pose : views)
    volume->integrate(render(s, kinect(), pose), kinect(), pose);
  return volume;
}

/// How a ray cast agrees with the analytic surface.
struct Agreement {
  std::size_t both = 0, missed = 0, spurious = 0;
  std::size_t compared = 0;     ///< hits on both at incidence below 70 degrees
  std::vector<double> offsets;  ///< |signed distance| of compared hits from the surface, m
  double worstOffset = 0.0;
  double worstNormalDeg = 0.0;  ///< among the compared hits
  std::size_t normalsOver = 0;  ///< compared hits whose normal is off by more than the limit
};

Agreement compare(const TsdfVolume& volume, const Surface& s, const CameraIntrinsics& k,
                  const RigidTransform& pose, double normalLimitDeg) {
  const RayCastResult r = volume.rayCast(k, pose);
  EXPECT_EQ(r.depth.size(), cv::Size(k.width, k.height));
  EXPECT_EQ(r.normals.type(), CV_32FC3);
  const cv::Mat truth = render(s, k, pose);
  Agreement a;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const float t = truth.at<float>(v, u), d = r.depth.at<float>(v, u);
      if (t > 0 && d > 0) {
        ++a.both;
        const Eigen::Vector3d ray = k.backproject(u, v, 1.0);
        const Eigen::Vector3d world = pose * (double(d) * ray);
        const Eigen::Vector3d nTrue = pose.rotation().transpose() * s.normal(world);
        // Grazing rays (the rim) are where a fused field is least defined: compare below 70 deg.
        if (-nTrue.dot(ray.normalized()) < std::cos(70.0 * kPi / 180)) continue;
        ++a.compared;
        a.offsets.push_back(std::abs(s.distance(world)));
        a.worstOffset = std::max(a.worstOffset, a.offsets.back());
        const cv::Vec3f n = r.normals.at<cv::Vec3f>(v, u);
        const double angle =
            std::acos(std::clamp(nTrue.dot(Eigen::Vector3d(n[0], n[1], n[2])), -1.0, 1.0)) * 180 /
            kPi;
        a.worstNormalDeg = std::max(a.worstNormalDeg, angle);
        if (angle > normalLimitDeg) ++a.normalsOver;
      } else if (t > 0) {
        ++a.missed;
      } else if (d > 0) {
        ++a.spurious;
      }
    }
  }
  return a;
}

/// The `q` quantile of `values` (0..1).
double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const auto at = values.begin() + std::ptrdiff_t(q * double(values.size() - 1));
  std::nth_element(values.begin(), at, values.end());
  return *at;
}

double mean(const std::vector<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v;
  return values.empty() ? 0.0 : sum / double(values.size());
}

/// Hits on the fused sphere: the zero crossing of the fused field is the surface within 0.1 voxel
/// almost everywhere (test_tsdf.cpp samples it along 400 normals) and within 0.2 voxel at worst
/// (where the trilinear cells bend it most); the ray cast must find that crossing.
void expectOnTheSurface(const Agreement& a) {
  EXPECT_LT(quantile(a.offsets, 0.99), 0.1 * kVoxel) << "99 % of the hits within 0.1 voxel";
  EXPECT_LT(mean(a.offsets), 0.03 * kVoxel);
  EXPECT_LT(a.worstOffset, 0.2 * kVoxel) << "hit " << a.worstOffset / kVoxel << " voxels off";
}

// ---------------------------------------------------------------------------------------------
// A sphere fused from all around

class RayCastSphere : public ::testing::Test {
 protected:
  static constexpr double kRadius = 0.25;
  static inline const Eigen::Vector3d kCentre{0.103, -0.047, 0.211};  // off the voxel grid

  static void SetUpTestSuite() {
    std::vector<RigidTransform> views = {lookAt(kCentre + Eigen::Vector3d(0, -0.9, 0), kCentre),
                                         lookAt(kCentre + Eigen::Vector3d(0, 0.9, 0), kCentre)};
    for (double elev : {-60.0, -20.0, 20.0, 60.0}) {
      for (int i = 0; i < 6; ++i) {
        const double az = 2 * kPi * (i + 0.5 * (elev > 0)) / 6, el = elev * kPi / 180;
        views.push_back(
            lookAt(kCentre + 0.9 * Eigen::Vector3d(std::cos(el) * std::sin(az), -std::sin(el),
                                                   std::cos(el) * std::cos(az)),
                   kCentre));
      }
    }
    volume = fuse(sphere(kCentre, kRadius), views).release();
  }
  static void TearDownTestSuite() {
    delete volume;
    volume = nullptr;
  }
  static inline TsdfVolume* volume = nullptr;
};

TEST_F(RayCastSphere, DepthAndNormalsAtFullAndReducedResolution) {
  const RigidTransform pose = lookAt(kCentre + Eigen::Vector3d(0.35, -0.3, -0.7), kCentre);
  for (const double scale : {1.0, 0.5, 0.25}) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    const CameraIntrinsics k = kinect().scaled(scale);
    const Agreement a = compare(*volume, sphere(kCentre, kRadius), k, pose, 5.0);
    ASSERT_GT(a.compared, std::size_t(0.5 * 50000 * scale * scale));
    expectOnTheSurface(a);
    EXPECT_LT(a.normalsOver, a.compared / 100) << "worst normal " << a.worstNormalDeg << " deg";
    // Only silhouette pixels (grazing rays) may disagree on hit / no hit.
    EXPECT_LT(a.missed + a.spurious, a.both / 50)
        << a.missed << " missed, " << a.spurious << " spurious";
  }
}

TEST_F(RayCastSphere, MostRaysMissInEmptySpace) {
  // The sphere in one corner of the view: about 97 % of the rays meet nothing.
  const Eigen::Vector3d eye = kCentre + Eigen::Vector3d(0, 0, -2.5);
  const RigidTransform pose = lookAt(eye, kCentre + Eigen::Vector3d(0.9, 0.6, 0));
  const Agreement a = compare(*volume, sphere(kCentre, kRadius), kinect(), pose, 5.0);
  ASSERT_GT(a.both, 1000u);
  EXPECT_LT(a.both, std::size_t(0.1 * 640 * 480));
  expectOnTheSurface(a);
  EXPECT_LT(a.missed + a.spurious, a.both / 20);
}

TEST_F(RayCastSphere, CameraInsideTheSphereSeesNothing) {
  // From the centre every ray meets the inside of the band first: the back of the surface, which
  // is no crossing from positive to negative.
  const RayCastResult r =
      volume->rayCast(kinect(), lookAt(kCentre, kCentre + Eigen::Vector3d(0, 0, 1)));
  EXPECT_EQ(cv::countNonZero(r.depth), 0);
}

// ---------------------------------------------------------------------------------------------
// A plane seen from a few poses

class RayCastPlane : public ::testing::Test {
 protected:
  static inline const Eigen::Vector3d kNormal = Eigen::Vector3d(0.2, -0.3, -1.0).normalized();
  static inline const Eigen::Vector3d kPoint{0.02, -0.01, 1.5};

  static Surface surface() { return plane(kNormal, kNormal.dot(kPoint)); }

  static void SetUpTestSuite() {
    std::vector<RigidTransform> views;
    for (int i = 0; i < 5; ++i) {
      const Eigen::Vector3d eye(0.05 * std::cos(1.3 * i), 0.04 * std::sin(1.3 * i), 0.03 * i);
      views.push_back(lookAt(eye, kPoint + Eigen::Vector3d(0.02 * i, 0, 0)));
    }
    volume = fuse(surface(), views).release();
  }
  static void TearDownTestSuite() {
    delete volume;
    volume = nullptr;
  }
  static inline TsdfVolume* volume = nullptr;
};

TEST_F(RayCastPlane, DepthAndNormalsAtFullAndReducedResolution) {
  const RigidTransform pose = lookAt(Eigen::Vector3d(-0.06, 0.03, 0.1), kPoint);
  for (const double scale : {1.0, 0.5, 0.25}) {
    SCOPED_TRACE("scale " + std::to_string(scale));
    const Agreement a = compare(*volume, surface(), kinect().scaled(scale), pose, 2.0);
    ASSERT_GT(a.compared, std::size_t(0.5 * 640 * 480 * scale * scale));
    EXPECT_LT(a.worstOffset, 0.1 * kVoxel) << "hit " << a.worstOffset / kVoxel << " voxels off";
    EXPECT_EQ(a.normalsOver, 0u) << "worst normal " << a.worstNormalDeg << " deg";
  }
}

TEST_F(RayCastPlane, CameraInsideTheVolumeInFrontOfThePlane) {
  // 2.5 cm in front of the plane: the camera sits in allocated blocks of the band, and its rays
  // start in observed free space (positive distance).
  const Eigen::Vector3d eye = kPoint + 0.025 * kNormal;
  const RigidTransform pose = lookAt(eye, kPoint);
  RayCastOptions ro;
  ro.minDepth = 0.0;
  const RayCastResult r = volume->rayCast(kinect(), pose, ro);
  const cv::Mat truth = render(surface(), kinect(), pose);
  double worst = 0.0;
  std::size_t hits = 0;
  for (int v = 160; v < 320; ++v) {
    for (int u = 220; u < 420; ++u) {
      const float d = r.depth.at<float>(v, u), t = truth.at<float>(v, u);
      ASSERT_GT(d, 0.0f) << "no hit at pixel " << u << ", " << v;
      worst = std::max(worst, double(std::abs(d - t)));
      ++hits;
    }
  }
  EXPECT_GT(hits, 0u);
  // Along rays within 25 degrees of the normal, 0.1 voxel off the plane is at most 0.11 voxel.
  EXPECT_LT(worst, 0.11 * kVoxel) << worst / kVoxel << " voxels";
}

}  // namespace
}  // namespace geomr
