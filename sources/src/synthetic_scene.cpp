#include "synthetic_scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"

namespace geomr::detail {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();
/// Ray parameters below this (metres) are self-intersections.
constexpr double kMinT = 1e-6;

using Primitive = SyntheticScene::Primitive;

struct Hit {
  double t = kInf;                                   ///< ray parameter (metres along the unit ray)
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< world frame, against the ray
  int label = 0;
  const SyntheticMaterial* material = nullptr;
};

/// Rotation about the world up axis (-Y): applied to box-frame vectors.
Eigen::Vector3d yawRotate(const Eigen::Vector3d& v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]};
}

void intersectPlane(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                    Hit& hit) {
  const double denom = p.normal.dot(d);
  if (std::abs(denom) < 1e-12) return;
  const double t = -(p.normal.dot(o) + p.offset) / denom;
  if (t > kMinT && t < hit.t) {
    hit.t = t;
    hit.normal = denom < 0 ? p.normal : Eigen::Vector3d(-p.normal);
    hit.label = p.label;
    hit.material = &p.material;
  }
}

void intersectSphere(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                     Hit& hit) {
  const Eigen::Vector3d oc = o - p.centre;
  const double b = oc.dot(d), c = oc.dot(oc) - p.radius * p.radius;
  const double disc = b * b - c;
  if (disc < 0) return;
  const double sq = std::sqrt(disc);
  double t = -b - sq;
  if (t <= kMinT) t = -b + sq;
  if (t > kMinT && t < hit.t) {
    hit.t = t;
    hit.normal = (o + d * t - p.centre) * (1.0 / p.radius);
    if (hit.normal.dot(d) > 0) hit.normal = -hit.normal;
    hit.label = 0;
    hit.material = &p.material;
  }
}

/// Slab test in the box frame.
void intersectBox(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                  Hit& hit) {
  const Eigen::Vector3d lo = yawRotate(o - p.centre, -p.yaw), ld = yawRotate(d, -p.yaw);
  double tNear = -kInf, tFar = kInf;
  int axisNear = -1;
  bool nearIsMax = false;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(ld[a]) < 1e-12) {
      if (std::abs(lo[a]) > p.halfExtents[a]) return;
      continue;
    }
    double t0 = (-p.halfExtents[a] - lo[a]) / ld[a], t1 = (p.halfExtents[a] - lo[a]) / ld[a];
    bool maxFace = false;  // t0 hits the -face
    if (t0 > t1) {
      std::swap(t0, t1);
      maxFace = true;
    }
    if (t0 > tNear) {
      tNear = t0;
      axisNear = a;
      nearIsMax = maxFace;
    }
    tFar = std::min(tFar, t1);
  }
  if (axisNear < 0 || tNear > tFar || tNear <= kMinT || tNear >= hit.t) return;
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  n[axisNear] = nearIsMax ? 1.0 : -1.0;
  hit.t = tNear;
  hit.normal = yawRotate(n, p.yaw);
  hit.label = p.label + 2 * axisNear + (nearIsMax ? 1 : 0);
  hit.material = &p.material;
}

void intersect(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit& hit) {
  switch (p.kind) {
    case Primitive::Kind::Plane:
      intersectPlane(p, o, d, hit);
      break;
    case Primitive::Kind::Sphere:
      intersectSphere(p, o, d, hit);
      break;
    case Primitive::Kind::Box:
      intersectBox(p, o, d, hit);
      break;
  }
}

/// Linear RGB of a hit: the albedo (with its checker) under one directional light from
/// above-left-front plus ambient.
Eigen::Vector3f shade(const Hit& hit, const Eigen::Vector3d& point) {
  const SyntheticMaterial& m = *hit.material;
  Eigen::Vector3f albedo = m.albedo;
  if (m.checkerSize > 0) {
    const long cell = static_cast<long>(std::floor(point[0] / m.checkerSize)) +
                      static_cast<long>(std::floor(point[1] / m.checkerSize)) +
                      static_cast<long>(std::floor(point[2] / m.checkerSize));
    if (cell % 2 != 0) albedo *= m.checkerContrast;
  }
  Eigen::Vector3d light(0.3, -1.0, -0.4);
  light *= 1.0 / light.norm();
  const float lambert = static_cast<float>(std::max(0.0, hit.normal.dot(light)));
  return albedo * (0.25f + 0.75f * lambert);
}

std::uint8_t toSrgb8(float linear) {
  return static_cast<std::uint8_t>(std::lround(linearToSrgb(linear) * 255.0f));
}

/// A pinhole camera placed in the world, casting rays into the primitives.
struct RayCaster {
  const std::vector<Primitive>& primitives;
  const CameraIntrinsics& k;
  const Eigen::Matrix3d& rotation;  ///< camera-to-world
  Eigen::Vector3d origin;           ///< camera centre, world frame

  /// The ray through pixel (x, y), camera frame, z = 1.
  Eigen::Vector3d ray(double x, double y) const {
    return {(x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0};
  }
  /// Depth along the optical axis of the first hit of the ray through (x, y); 0 for none.
  double cast(double x, double y, Hit& hit) const {
    const Eigen::Vector3d r = ray(x, y);
    const double rayLen = r.norm();
    const Eigen::Vector3d dir = rotation * (r * (1.0 / rayLen));
    hit = Hit{};
    for (const Primitive& p : primitives) intersect(p, origin, dir, hit);
    return hit.material ? hit.t / rayLen : 0.0;
  }
};

/// The images of one view, before the noise model's dropouts.
struct ViewImages {
  SyntheticView view;
  cv::Mat cosine;  ///< CV_32FC1 |cos| of the angle between ray and normal
};

/// Kinect v1 depth of pixel (u, v): the ray jittered laterally, axial Gaussian noise and the
/// disparity quantisation; 0 outside the range. The draws come from the row's `rng` in a fixed
/// order.
double noisyDepth(const RayCaster& caster, int u, int v, const KinectNoiseModel& noise,
                  std::mt19937_64& rng, std::normal_distribution<double>& gauss) {
  Hit jittered;
  const double ju = u + noise.lateralSigmaPx * gauss(rng);
  const double jv = v + noise.lateralSigmaPx * gauss(rng);
  double z = caster.cast(ju, jv, jittered);
  if (z > 0) {
    z += noise.axialSigma(z) * gauss(rng);
    const double fb = caster.k.fx * noise.baseline;
    const double disparity = std::round(fb / z * noise.disparitySubpixel) / noise.disparitySubpixel;
    z = disparity > 0 ? fb / disparity : 0.0;
  }
  return z < noise.minRange || z > noise.maxRange ? 0.0 : z;
}

/// Casts every pixel: exact depth, normals, labels and colour, and the depth with the noise of
/// noisyDepth() (exact when noise is off).
ViewImages castPixels(const RayCaster& caster, const KinectNoiseModel& noise, std::uint64_t seed,
                      std::size_t frameIndex) {
  const CameraIntrinsics& k = caster.k;
  ViewImages out;
  SyntheticGroundTruth& truth = out.view.truth;
  truth.depth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  truth.normals = cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar(0, 0, 0));
  truth.planeLabels = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(0));
  out.view.color = cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar(0, 0, 0));
  out.view.depth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  out.cosine = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));

  cv::parallel_for_(cv::Range(0, k.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                        static_cast<std::uint32_t>(frameIndex), static_cast<std::uint32_t>(v)};
      std::mt19937_64 rng(seq);
      std::normal_distribution<double> gauss(0.0, 1.0);
      for (int u = 0; u < k.width; ++u) {
        Hit hit;
        const double z = caster.cast(u, v, hit);
        if (!(z > 0)) continue;
        const Eigen::Vector3d ray = caster.ray(u, v);
        const Eigen::Vector3d point = caster.origin + caster.rotation * (ray * z);
        const Eigen::Vector3d n = caster.rotation.transpose() * hit.normal;
        truth.depth.at<float>(v, u) = static_cast<float>(z);
        truth.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(
            static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()));
        truth.planeLabels.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(hit.label);
        const Eigen::Vector3f c = shade(hit, point);
        out.view.color.at<cv::Vec3b>(v, u) = cv::Vec3b(toSrgb8(c[0]), toSrgb8(c[1]), toSrgb8(c[2]));
        out.cosine.at<float>(v, u) = static_cast<float>(std::abs(n.dot(ray)) / ray.norm());
        // Without noise the depth is exact, but the range limits still apply.
        const float exact = static_cast<float>(z);
        const bool inRange = !(exact < noise.minRange || exact > noise.maxRange);
        out.view.depth.at<float>(v, u) =
            noise.enabled ? static_cast<float>(noisyDepth(caster, u, v, noise, rng, gauss))
                          : (inRange ? exact : 0.0f);
      }
    }
  });
  return out;
}

/// The noise model's missing pixels: at grazing incidence and at depth discontinuities of the
/// exact depth, drawn from generators seeded by (seed, frameIndex, row).
void dropMissingPixels(ViewImages& images, const KinectNoiseModel& noise, std::uint64_t seed,
                       std::size_t frameIndex) {
  cv::Mat& depth = images.view.depth;
  const cv::Mat& exact = images.view.truth.depth;
  const double c0 = std::cos(noise.grazingStartDeg * kPi / 180.0);
  const double c1 = std::cos(noise.grazingEndDeg * kPi / 180.0);
  for (int v = 0; v < depth.rows; ++v) {
    std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(frameIndex),
                      static_cast<std::uint32_t>(v), 0x5eedu};
    std::mt19937 rng(seq);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int u = 0; u < depth.cols; ++u) {
      float& d = depth.at<float>(v, u);
      const double r = uniform(rng);
      if (!(d > 0)) continue;
      const double c = images.cosine.at<float>(v, u);
      const double pGrazing = std::clamp((c0 - c) / (c0 - c1), 0.0, 1.0);
      const float z = exact.at<float>(v, u);
      bool edge = false;
      for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= depth.cols || vv >= depth.rows) continue;
        const float zz = exact.at<float>(vv, uu);
        if (std::abs(zz - z) > 0.02f + 0.04f * z) edge = true;
      }
      const double pDrop = std::max(pGrazing, edge ? noise.edgeDropProbability : 0.0);
      if (r < pDrop) d = 0.0f;
    }
  }
}

}  // namespace

int SyntheticScene::addPlane(const Eigen::Vector3d& normal, double offset,
                             const SyntheticMaterial& material) {
  const double len = normal.norm();
  if (!(len > 0) || !std::isfinite(offset)) throw PreconditionError("addPlane: degenerate plane");
  Primitive p;
  p.kind = Primitive::Kind::Plane;
  p.normal = normal / len;
  p.offset = offset / len;
  p.label = mNextLabel++;
  p.material = material;
  mPrimitives.push_back(p);
  return p.label;
}

int SyntheticScene::addBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& halfExtents,
                           double yawRadians, const SyntheticMaterial& material) {
  if (!(halfExtents.minCoeff() > 0)) throw PreconditionError("addBox: half extents must be > 0");
  Primitive p;
  p.kind = Primitive::Kind::Box;
  p.centre = centre;
  p.halfExtents = halfExtents;
  p.yaw = yawRadians;
  p.label = mNextLabel;
  mNextLabel += 6;
  p.material = material;
  mPrimitives.push_back(p);
  return p.label;
}

void SyntheticScene::addSphere(const Eigen::Vector3d& centre, double radius,
                               const SyntheticMaterial& material) {
  if (!(radius > 0)) throw PreconditionError("addSphere: radius must be > 0");
  Primitive p;
  p.kind = Primitive::Kind::Sphere;
  p.centre = centre;
  p.radius = radius;
  p.material = material;
  mPrimitives.push_back(p);
}

SyntheticScene SyntheticScene::tableScene() {
  SyntheticScene scene;
  const SyntheticMaterial floor{{0.55f, 0.45f, 0.35f}, 0.25, 0.7f};
  const SyntheticMaterial wall{{0.8f, 0.8f, 0.75f}, 0.0, 1.0f};
  const SyntheticMaterial wood{{0.6f, 0.4f, 0.25f}, 0.1, 0.8f};
  const auto plain = [](float r, float g, float b) {
    return SyntheticMaterial{{r, g, b}, 0.0, 1.0f};
  };
  scene.addPlane({0, -1, 0}, 0.0, floor);                    // floor y = 0, normal up (-Y)
  scene.addPlane({0, 0, -1}, 1.2, wall);                     // back wall z = 1.2
  scene.addPlane({1, 0, 0}, 2.0, wall);                      // side wall x = -2
  scene.addBox({0, -0.69, 0}, {0.6, 0.06, 0.4}, 0.0, wood);  // table top y = -0.75 .. -0.63
  for (const double x : {-0.55, 0.55}) {
    for (const double z : {-0.35, 0.35}) {
      scene.addBox({x, -0.315, z}, {0.025, 0.315, 0.025}, 0.0, wood);
    }
  }
  scene.addBox({0.25, -0.85, 0.1}, {0.1, 0.1, 0.08}, 0.35, plain(0.2f, 0.4f, 0.7f));
  scene.addBox({-0.3, -0.81, 0.2}, {0.08, 0.06, 0.12}, -0.2, plain(0.7f, 0.3f, 0.2f));
  scene.addSphere({-0.25, -0.87, -0.15}, 0.12, plain(0.3f, 0.7f, 0.3f));
  scene.addSphere({0.3, -0.8, -0.2}, 0.05, plain(0.8f, 0.8f, 0.2f));
  // A bump: a sphere of 8 cm radius sunk into the table top so that 4 cm stand out.
  scene.addSphere({0.0, -0.71, -0.05}, 0.08, wood);
  return scene;
}

RigidTransform lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  Eigen::Vector3d z = target - eye;
  if (!(z.norm() > 0)) throw PreconditionError("lookAt: eye and target coincide");
  z *= 1.0 / z.norm();
  const Eigen::Vector3d up(0, -1, 0);
  Eigen::Vector3d x = z.cross(up);  // OpenCV camera: x right, y down, z forward
  if (!(x.norm() > 1e-9)) throw PreconditionError("lookAt: view direction parallel to up");
  x *= 1.0 / x.norm();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return RigidTransform(r, eye);
}

SyntheticView SyntheticScene::render(const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
                                     const KinectNoiseModel& noise, std::uint64_t seed,
                                     std::size_t frameIndex) const {
  k.validate("synthetic camera");
  if (k.hasDistortion()) throw PreconditionError("SyntheticScene::render: distortion unsupported");
  const RayCaster caster{mPrimitives, k, cameraToWorld.rotation(), cameraToWorld.translation()};
  ViewImages images = castPixels(caster, noise, seed, frameIndex);
  if (noise.enabled) dropMissingPixels(images, noise, seed, frameIndex);
  return std::move(images.view);
}

}  // namespace geomr::detail
