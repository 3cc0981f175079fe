#include "geomr/sources/synthetic_scene.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"

namespace geomr {

namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

struct Hit {
  double t = kInf;   ///< ray parameter (metres along the unit ray)
  cv::Vec3d normal;  ///< world frame, against the ray
  int label = 0;
  const SyntheticMaterial* material = nullptr;
};

/// Rotation about the world up axis (-Y): applied to box-frame vectors.
cv::Vec3d yawRotate(const cv::Vec3d& v, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]};
}

void intersect(const SyntheticScene::Primitive& p, const cv::Vec3d& o, const cv::Vec3d& d,
               Hit& hit) {
  using Kind = SyntheticScene::Primitive::Kind;
  if (p.kind == Kind::Plane) {
    const double denom = p.normal.dot(d);
    if (std::abs(denom) < 1e-12) return;
    const double t = -(p.normal.dot(o) + p.offset) / denom;
    if (t > 1e-6 && t < hit.t) {
      hit.t = t;
      hit.normal = denom < 0 ? p.normal : -p.normal;
      hit.label = p.label;
      hit.material = &p.material;
    }
  } else if (p.kind == Kind::Sphere) {
    const cv::Vec3d oc = o - p.centre;
    const double b = oc.dot(d), c = oc.dot(oc) - p.radius * p.radius;
    const double disc = b * b - c;
    if (disc < 0) return;
    const double sq = std::sqrt(disc);
    double t = -b - sq;
    if (t <= 1e-6) t = -b + sq;
    if (t > 1e-6 && t < hit.t) {
      hit.t = t;
      hit.normal = (o + d * t - p.centre) * (1.0 / p.radius);
      if (hit.normal.dot(d) > 0) hit.normal = -hit.normal;
      hit.label = 0;
      hit.material = &p.material;
    }
  } else {
    // Slabs in the box frame.
    const cv::Vec3d lo = yawRotate(o - p.centre, -p.yaw), ld = yawRotate(d, -p.yaw);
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
    if (axisNear < 0 || tNear > tFar || tNear <= 1e-6 || tNear >= hit.t) return;
    cv::Vec3d n(0, 0, 0);
    n[axisNear] = nearIsMax ? 1.0 : -1.0;
    hit.t = tNear;
    hit.normal = yawRotate(n, p.yaw);
    hit.label = p.label + 2 * axisNear + (nearIsMax ? 1 : 0);
    hit.material = &p.material;
  }
}

cv::Vec3f shade(const Hit& hit, const cv::Vec3d& point) {
  const SyntheticMaterial& m = *hit.material;
  cv::Vec3f albedo = m.albedo;
  if (m.checkerSize > 0) {
    const long cell = static_cast<long>(std::floor(point[0] / m.checkerSize)) +
                      static_cast<long>(std::floor(point[1] / m.checkerSize)) +
                      static_cast<long>(std::floor(point[2] / m.checkerSize));
    if (cell % 2 != 0) albedo *= m.checkerContrast;
  }
  // One directional light from above-left-front plus ambient; linear -> 8-bit sRGB.
  cv::Vec3d light(0.3, -1.0, -0.4);
  light *= 1.0 / cv::norm(light);
  const float lambert = static_cast<float>(std::max(0.0, hit.normal.dot(light)));
  return albedo * (0.25f + 0.75f * lambert);
}

std::uint8_t toSrgb8(float linear) {
  const float c = std::clamp(linear, 0.0f, 1.0f);
  const float s = c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
  return static_cast<std::uint8_t>(std::lround(s * 255.0f));
}

/// "<stem><index, 6 digits><suffix>", the numbering of 7-Scenes and `geomr condition`.
std::string numbered(const char* stem, std::size_t index, const char* suffix) {
  std::ostringstream name;
  name << stem << std::setw(6) << std::setfill('0') << index << suffix;
  return name.str();
}

}  // namespace

int SyntheticScene::addPlane(const cv::Vec3d& normal, double offset,
                             const SyntheticMaterial& material) {
  const double len = cv::norm(normal);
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

int SyntheticScene::addBox(const cv::Vec3d& centre, const cv::Vec3d& halfExtents, double yawRadians,
                           const SyntheticMaterial& material) {
  if (!(halfExtents[0] > 0 && halfExtents[1] > 0 && halfExtents[2] > 0)) {
    throw PreconditionError("addBox: half extents must be > 0");
  }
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

void SyntheticScene::addSphere(const cv::Vec3d& centre, double radius,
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
  scene.addPlane({0, -1, 0}, 0.0, floor);                    // floor y = 0, normal up (-Y)
  scene.addPlane({0, 0, -1}, 1.2, wall);                     // back wall z = 1.2
  scene.addPlane({1, 0, 0}, 2.0, wall);                      // side wall x = -2
  scene.addBox({0, -0.69, 0}, {0.6, 0.06, 0.4}, 0.0, wood);  // table top y = -0.75 .. -0.63
  for (const double x : {-0.55, 0.55}) {
    for (const double z : {-0.35, 0.35}) {
      scene.addBox({x, -0.315, z}, {0.025, 0.315, 0.025}, 0.0, wood);
    }
  }
  scene.addBox({0.25, -0.85, 0.1}, {0.1, 0.1, 0.08}, 0.35, {{0.2f, 0.4f, 0.7f}, 0.0, 1.0f});
  scene.addBox({-0.3, -0.81, 0.2}, {0.08, 0.06, 0.12}, -0.2, {{0.7f, 0.3f, 0.2f}, 0.0, 1.0f});
  scene.addSphere({-0.25, -0.87, -0.15}, 0.12, {{0.3f, 0.7f, 0.3f}, 0.0, 1.0f});
  scene.addSphere({0.3, -0.8, -0.2}, 0.05, {{0.8f, 0.8f, 0.2f}, 0.0, 1.0f});
  // A bump: a sphere of 8 cm radius sunk into the table top so that 4 cm stand out.
  scene.addSphere({0.0, -0.71, -0.05}, 0.08, {{0.6f, 0.4f, 0.25f}, 0.1, 0.8f});
  return scene;
}

RigidTransform lookAt(const cv::Vec3d& eye, const cv::Vec3d& target) {
  cv::Vec3d z = target - eye;
  if (!(cv::norm(z) > 0)) throw PreconditionError("lookAt: eye and target coincide");
  z *= 1.0 / cv::norm(z);
  const cv::Vec3d up(0, -1, 0);
  cv::Vec3d x = z.cross(up);  // OpenCV camera: x right, y down, z forward
  if (!(cv::norm(x) > 1e-9)) throw PreconditionError("lookAt: view direction parallel to up");
  x *= 1.0 / cv::norm(x);
  const cv::Vec3d y = z.cross(x);
  Eigen::Matrix3d r;
  r << x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2];
  return RigidTransform(r, Eigen::Vector3d(eye[0], eye[1], eye[2]));
}

SyntheticScene::Frame SyntheticScene::render(const CameraIntrinsics& k,
                                             const RigidTransform& cameraToWorld,
                                             const KinectNoiseModel& noise, std::uint64_t seed,
                                             std::size_t frameIndex) const {
  k.validate("synthetic camera");
  if (k.hasDistortion()) throw PreconditionError("SyntheticScene::render: distortion unsupported");
  const Eigen::Matrix3d& R = cameraToWorld.rotation();
  const Eigen::Vector3d& t = cameraToWorld.translation();
  const cv::Vec3d origin(t.x(), t.y(), t.z());
  const auto toWorld = [&](const cv::Vec3d& c) {
    const Eigen::Vector3d w = R * Eigen::Vector3d(c[0], c[1], c[2]);
    return cv::Vec3d(w.x(), w.y(), w.z());
  };
  const auto toCamera = [&](const cv::Vec3d& w) {
    const Eigen::Vector3d c = R.transpose() * Eigen::Vector3d(w[0], w[1], w[2]);
    return cv::Vec3d(c.x(), c.y(), c.z());
  };
  // Depth along the optical axis of the hit of the ray through pixel (x, y).
  const auto cast = [&](double x, double y, Hit& hit) {
    cv::Vec3d ray((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
    const double rayLen = cv::norm(ray);
    const cv::Vec3d dir = toWorld(ray * (1.0 / rayLen));
    hit = Hit{};
    for (const Primitive& p : mPrimitives) intersect(p, origin, dir, hit);
    return hit.material ? hit.t / rayLen : 0.0;
  };

  Frame out;
  out.cleanDepth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  out.normals = cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar(0, 0, 0));
  out.planeLabels = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(0));
  cv::Mat color(k.height, k.width, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  cv::Mat cosine(k.height, k.width, CV_32FC1, cv::Scalar(0));
  const double fb = k.fx * noise.baseline;

  cv::parallel_for_(cv::Range(0, k.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                        static_cast<std::uint32_t>(frameIndex), static_cast<std::uint32_t>(v)};
      std::mt19937_64 rng(seq);
      std::normal_distribution<double> gauss(0.0, 1.0);
      for (int u = 0; u < k.width; ++u) {
        Hit hit;
        const double z = cast(u, v, hit);
        if (!(z > 0)) continue;
        const cv::Vec3d point =
            origin + toWorld(cv::Vec3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0) * z);
        const cv::Vec3d n = toCamera(hit.normal);
        out.cleanDepth.at<float>(v, u) = static_cast<float>(z);
        out.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(n);
        out.planeLabels.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(hit.label);
        const cv::Vec3f c = shade(hit, point);
        color.at<cv::Vec3b>(v, u) = cv::Vec3b(toSrgb8(c[0]), toSrgb8(c[1]), toSrgb8(c[2]));
        const cv::Vec3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        cosine.at<float>(v, u) = static_cast<float>(std::abs(n.dot(ray)) / cv::norm(ray));

        double zn = z;
        if (noise.enabled) {
          Hit jittered;
          const double ju = u + noise.lateralSigmaPx * gauss(rng);
          const double jv = v + noise.lateralSigmaPx * gauss(rng);
          zn = cast(ju, jv, jittered);
          if (zn > 0) {
            zn += noise.axialSigma(zn) * gauss(rng);
            const double disparity =
                std::round(fb / zn * noise.disparitySubpixel) / noise.disparitySubpixel;
            zn = disparity > 0 ? fb / disparity : 0.0;
          }
          if (zn < noise.minRange || zn > noise.maxRange) zn = 0.0;
        }
        depth.at<float>(v, u) = static_cast<float>(zn);
      }
    }
  });

  if (noise.enabled) {
    // Missing pixels at grazing incidence and at depth discontinuities of the exact depth.
    const double c0 = std::cos(noise.grazingStartDeg * kPi / 180.0);
    const double c1 = std::cos(noise.grazingEndDeg * kPi / 180.0);
    for (int v = 0; v < k.height; ++v) {
      std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(frameIndex),
                        static_cast<std::uint32_t>(v), 0x5eedu};
      std::mt19937 rng(seq);
      std::uniform_real_distribution<double> uniform(0.0, 1.0);
      for (int u = 0; u < k.width; ++u) {
        float& d = depth.at<float>(v, u);
        const double r = uniform(rng);
        if (!(d > 0)) continue;
        const double c = cosine.at<float>(v, u);
        const double pGrazing = std::clamp((c0 - c) / (c0 - c1), 0.0, 1.0);
        const float z = out.cleanDepth.at<float>(v, u);
        bool edge = false;
        for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= k.width || vv >= k.height) continue;
          const float zz = out.cleanDepth.at<float>(vv, uu);
          if (std::abs(zz - z) > 0.02f + 0.04f * z) edge = true;
        }
        const double pDrop = std::max(pGrazing, edge ? noise.edgeDropProbability : 0.0);
        if (r < pDrop) d = 0.0f;
      }
    }
  } else {
    // Without noise the depth is exact, but the range limits still apply.
    depth.forEach<float>([&](float& d, const int*) {
      if (d < noise.minRange || d > noise.maxRange) d = 0.0f;
    });
  }

  out.rgbd.color = color;
  out.rgbd.depth = depth;
  out.rgbd.colorIntrinsics = k;
  out.rgbd.depthIntrinsics = k;
  out.rgbd.cameraToWorld = cameraToWorld;
  out.rgbd.index = frameIndex;
  out.rgbd.timestamp = static_cast<double>(frameIndex) / 30.0;
  return out;
}

void SyntheticSequenceOptions::validate() const {
  const auto fail = [](const std::string& what) {
    throw PreconditionError("synthetic sequence: " + what);
  };
  if (frames < 1) fail("frames must be at least 1");
  if (width < 16 || height < 16 || width > 4096 || height > 4096) {
    fail("image size must be 16..4096 pixels");
  }
  if (!(focal > 0) || !std::isfinite(focal)) fail("focal must be > 0 pixels");
  if (!(distance > 0.3) || !std::isfinite(distance)) fail("distance must be > 0.3 metres");
  if (!(cameraHeight > 0.8) || !std::isfinite(cameraHeight))
    fail("height must be above the table (0.8 m)");
  if (!std::isfinite(sweepDeg) || std::abs(sweepDeg) > 360) fail("sweep must be within 360 deg");
}

void writeSyntheticSequence(const std::string& folder, const SyntheticSequenceOptions& options,
                            const std::function<void(int)>& onFrame) {
  options.validate();
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec || !fs::is_directory(folder)) {
    throw InputError("cannot create output folder '" + folder + "': " + ec.message());
  }
  const SyntheticScene scene = SyntheticScene::tableScene();
  const CameraIntrinsics k =
      CameraIntrinsics::fromFocal(options.width, options.height, options.focal, options.focal,
                                  options.width / 2.0, options.height / 2.0);
  {
    std::ostringstream text;
    text.precision(17);
    text << k.fx << " 0 " << k.cx << "\n0 " << k.fy << " " << k.cy << "\n0 0 1\n";
    writeTextAtomic((fs::path(folder) / "camera-intrinsics.txt").string(), text.str());
  }
  const cv::Vec3d target = SyntheticScene::tableTarget();
  for (int i = 0; i < options.frames; ++i) {
    const double a = options.frames > 1 ? (static_cast<double>(i) / (options.frames - 1) - 0.5) *
                                              options.sweepDeg * kPi / 180.0
                                        : 0.0;
    // Arc in front of the back wall (cameras at negative z looking towards +z).
    const cv::Vec3d eye(options.distance * std::sin(a), -options.cameraHeight,
                        -options.distance * std::cos(a));
    const RigidTransform pose = lookAt(eye, target);
    const SyntheticScene::Frame f =
        scene.render(k, pose, options.noise, options.seed, static_cast<std::size_t>(i));
    const std::string base = (fs::path(folder) / numbered("frame-", i, "")).string();
    writeImageAtomic(base + ".color.png", f.rgbd.color);
    cv::Mat mm;
    f.rgbd.depth.convertTo(mm, CV_16UC1, 1000.0);
    writeImageAtomic(base + ".depth.png", mm, false);
    std::ostringstream poseText;
    poseText.precision(17);
    const Eigen::Matrix4d m = pose.matrix();
    for (int r = 0; r < 4; ++r) {
      poseText << m(r, 0) << "\t" << m(r, 1) << "\t" << m(r, 2) << "\t" << m(r, 3) << "\n";
    }
    writeTextAtomic(base + ".pose.txt", poseText.str());
    writeImageAtomic((fs::path(folder) / numbered("normals_", i, ".exr")).string(), f.normals);
    writeImageAtomic((fs::path(folder) / numbered("planes_", i, ".png")).string(), f.planeLabels,
                     false);
    if (onFrame) onFrame(i + 1);
  }
}

SyntheticGroundTruth readSyntheticGroundTruth(const std::string& folder, std::size_t index) {
  SyntheticGroundTruth gt;
  const fs::path normals = fs::path(folder) / numbered("normals_", index, ".exr");
  const fs::path planes = fs::path(folder) / numbered("planes_", index, ".png");
  if (!fs::exists(normals) || !fs::exists(planes)) return gt;
  gt.normals = readFloatImage(normals.string());
  if (gt.normals.type() != CV_32FC3) {
    throw InputError("'" + normals.string() + "': expected a 3-channel float EXR");
  }
  gt.planeLabels = readDepthImage16(planes.string());
  if (gt.planeLabels.size() != gt.normals.size()) {
    throw InputError("'" + planes.string() + "': size differs from '" + normals.string() + "'");
  }
  return gt;
}

}  // namespace geomr
