// TSDF fusion against analytic geometry (sphere, plane, slab) rendered exactly per pixel, and on
// the bundled real 7-Scenes frames. Expected values come from the geometry, not from the code.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <numeric>
#include <optional>
#include <unordered_map>
#include <vector>

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "analytic_depth.hpp"
#include "file_size_limit.hpp"
#include "geomr/core/error.hpp"
#include "geomr/fusion/tsdf_volume.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

constexpr double kPi = 3.14159265358979323846;

CameraIntrinsics kinect() { return CameraIntrinsics::fromFocal(640, 480, 525, 525, 319.5, 239.5); }

using Scene = test::RayHit;
using test::lookAt;

cv::Mat render(const Scene& scene, const CameraIntrinsics& k, const RigidTransform& pose) {
  return test::renderDepth(scene, k, pose);
}

Scene sphere(const Eigen::Vector3d& c, double r) { return test::sphereHit(c, r); }
Scene plane(const Eigen::Vector3d& n, double offset) { return test::planeHit(n, offset); }

/// The slab zFront <= z <= zBack, infinite in x and y.
Scene slab(double zFront, double zBack) {
  return
      [zFront, zBack](const Eigen::Vector3d& o, const Eigen::Vector3d& d) -> std::optional<double> {
        if (std::abs(d.z()) < 1e-12) return std::nullopt;
        const double face = d.z() > 0 ? zFront : zBack;
        const double t = (face - o.z()) / d.z();
        return t > 0 ? std::optional<double>(t) : std::nullopt;
      };
}

/// Distance of the zero crossing of the fused field from `surface` along `normal` (metres),
/// found by sampling [-range, range] finely; nullopt when no crossing is observed.
std::optional<double> crossingOffset(const TsdfVolume& volume, const Eigen::Vector3d& surface,
                                     const Eigen::Vector3d& normal, double range, double step) {
  std::optional<float> prev;
  double sPrev = 0;
  for (double s = -range; s <= range; s += step) {
    const auto f = volume.sampleDistance(surface + normal * s);
    if (f && prev && (*prev < 0) != (*f < 0)) {
      return sPrev + (s - sPrev) * double(*prev) / double(*prev - *f);
    }
    prev = f;
    sPrev = s;
  }
  return std::nullopt;
}

struct EdgeCounts {
  std::size_t edges = 0, boundary = 0, nonManifold = 0, sameDirectionTwice = 0;
};

EdgeCounts countEdges(const Mesh& mesh) {
  std::unordered_map<std::uint64_t, int> undirected, directed;
  auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t(a) << 32) | b; };
  for (std::size_t i = 0; i < mesh.triangleCount(); ++i) {
    const auto t = mesh.triangle(i);
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = t[e], b = t[(e + 1) % 3];
      ++directed[key(a, b)];
      ++undirected[key(std::min(a, b), std::max(a, b))];
    }
  }
  EdgeCounts c;
  c.edges = undirected.size();
  for (const auto& [k, n] : undirected) {
    if (n == 1) ++c.boundary;
    if (n > 2) ++c.nonManifold;
  }
  for (const auto& [k, n] : directed) {
    if (n > 1) ++c.sameDirectionTwice;
  }
  return c;
}

// ---------------------------------------------------------------------------------------------
// Options and bad input

TEST(TsdfOptions, RejectsInvalidValues) {
  EXPECT_NO_THROW(TsdfVolumeOptions{}.validate());
  auto bad = [](auto mutate) {
    TsdfVolumeOptions o;
    mutate(o);
    EXPECT_THROW(o.validate(), PreconditionError);
    EXPECT_THROW(TsdfVolume{o}, PreconditionError);
  };
  bad([](TsdfVolumeOptions& o) { o.voxelSize = 0.0; });
  bad([](TsdfVolumeOptions& o) { o.voxelSize = std::nan(""); });
  bad([](TsdfVolumeOptions& o) { o.truncation = 0.015; });  // 1.5 voxels
  bad([](TsdfVolumeOptions& o) { o.maxWeight = 0.0f; });
  bad([](TsdfVolumeOptions& o) { o.minWeight = -1.0f; });
  bad([](TsdfVolumeOptions& o) { o.minWeight = 200.0f; });  // above maxWeight
  bad([](TsdfVolumeOptions& o) {
    o.minDepth = 3.0;
    o.maxDepth = 2.0;
  });
}

class TsdfBadInput : public ::testing::Test {
 protected:
  CameraIntrinsics k = kinect();
  RigidTransform pose = lookAt({0, 0, 0}, {0, 0, 1});
  cv::Mat depth = cv::Mat(480, 640, CV_32FC1, cv::Scalar(1.5f));
  TsdfVolume volume;

  /// Runs `f`, expects exception E mentioning `needle`, and a volume left untouched.
  template <typename E>
  void expectError(const std::function<void()>& f, const std::string& needle) {
    try {
      f();
      ADD_FAILURE() << "no exception, expected one mentioning '" << needle << "'";
    } catch (const E& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_EQ(volume.framesIntegrated(), 0u);
    EXPECT_EQ(volume.memoryStats().activeVoxels, 0u);
  }
  void expectInputError(const std::function<void()>& f, const std::string& needle) {
    expectError<InputError>(f, needle);
  }
};

TEST_F(TsdfBadInput, EmptyOrWrongImages) {
  // Images of the wrong type or size are the caller's mistake (core/error.hpp): preconditions.
  expectError<PreconditionError>([&] { volume.integrate(cv::Mat(), k, pose); }, "empty");
  expectError<PreconditionError>([&] { volume.integrate(cv::Mat(480, 640, CV_16UC1), k, pose); },
                                 "CV_32FC1");
  expectError<PreconditionError>(
      [&] { volume.integrate(cv::Mat(240, 320, CV_32FC1, 1.0), k, pose); }, "320 x 240");
  expectError<PreconditionError>(
      [&] { volume.integrate(depth, k, pose, cv::Mat(480, 640, CV_8UC1)); }, "CV_8UC3");
  // A frame without usable depth is bad data: an input error.
  expectInputError([&] { volume.integrate(cv::Mat(480, 640, CV_32FC1, 0.0), k, pose); },
                   "no valid pixel");
  expectInputError([&] { volume.integrate(cv::Mat(480, 640, CV_32FC1, 9.0), k, pose); },
                   "no valid pixel");  // all beyond maxDepth
}

TEST_F(TsdfBadInput, NonFiniteOrNonRigidPose) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  expectInputError(
      [&] { volume.integrate(depth, k, RigidTransform(r, Eigen::Vector3d(0, std::nan(""), 0))); },
      "non-finite");
  r(0, 0) = 1.1;  // a scale, not a rotation
  expectInputError([&] { volume.integrate(depth, k, RigidTransform(r, Eigen::Vector3d::Zero())); },
                   "not rigid");
  r = Eigen::Matrix3d::Identity();
  r(2, 2) = -1.0;  // a reflection (det -1)
  expectInputError([&] { volume.integrate(depth, k, RigidTransform(r, Eigen::Vector3d::Zero())); },
                   "not rigid");
  CameraIntrinsics badK = k;
  badK.fx = 0.0;
  expectInputError([&] { volume.integrate(depth, badK, pose); }, "intrinsics");
  EXPECT_THROW(volume.rayCast(k, RigidTransform(r, Eigen::Vector3d::Zero())), InputError);
}

// ---------------------------------------------------------------------------------------------
// Analytic sphere seen from all around

class TsdfSphere : public ::testing::Test {
 protected:
  static constexpr double kVoxel = 0.01, kTrunc = 0.04, kRadius = 0.25;
  static inline const Eigen::Vector3d kCentre{0.103, -0.047, 0.211};  // off the voxel grid

  static void SetUpTestSuite() {
    TsdfVolumeOptions o;
    o.voxelSize = kVoxel;
    o.truncation = kTrunc;
    volume = std::make_unique<TsdfVolume>(o);
    const Scene s = sphere(kCentre, kRadius);
    // Rings at elevations -60, -20, 20, 60 degrees and both poles, 0.9 m from the centre.
    std::vector<Eigen::Vector3d> eyes = {kCentre + Eigen::Vector3d(0, -0.9, 0),
                                         kCentre + Eigen::Vector3d(0, 0.9, 0)};
    for (double elev : {-60.0, -20.0, 20.0, 60.0}) {
      for (int i = 0; i < 6; ++i) {
        const double az = 2 * kPi * (i + 0.5 * (elev > 0)) / 6, el = elev * kPi / 180;
        eyes.push_back(kCentre + 0.9 * Eigen::Vector3d(std::cos(el) * std::sin(az), -std::sin(el),
                                                       std::cos(el) * std::cos(az)));
      }
    }
    for (const auto& eye : eyes) {
      const RigidTransform pose = lookAt(eye, kCentre);
      volume->integrate(render(s, kinect(), pose), kinect(), pose);
    }
  }
  static void TearDownTestSuite() { volume.reset(); }
  static inline std::unique_ptr<TsdfVolume> volume;

  /// Unit directions spread over the sphere (Fibonacci lattice).
  static std::vector<Eigen::Vector3d> directions(int n) {
    std::vector<Eigen::Vector3d> d;
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
      const double y = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - y * y);
      d.emplace_back(r * std::cos(golden * i), y, r * std::sin(golden * i));
    }
    return d;
  }
};

TEST_F(TsdfSphere, ZeroCrossingWithinATenthOfAVoxel) {
  double worst = 0.0, sum = 0.0;
  int n = 0;
  for (const auto& d : directions(400)) {
    const auto off = crossingOffset(*volume, kCentre + kRadius * d, d, 3 * kVoxel, 0.05 * kVoxel);
    ASSERT_TRUE(off) << "no zero crossing along " << d.transpose();
    worst = std::max(worst, std::abs(*off));
    sum += std::abs(*off);
    ++n;
  }
  EXPECT_LT(worst, 0.1 * kVoxel) << "worst " << worst / kVoxel << " voxels";
  EXPECT_LT(sum / n, 0.03 * kVoxel) << "mean " << sum / n / kVoxel << " voxels";
}

TEST_F(TsdfSphere, MeshIsClosedOrientedAndOnTheSurface) {
  const Mesh mesh = volume->extractMesh();
  ASSERT_GT(mesh.triangleCount(), 1000u);
  const EdgeCounts e = countEdges(mesh);
  EXPECT_EQ(e.boundary, 0u) << "every edge of a closed sphere is shared by two triangles";
  EXPECT_EQ(e.nonManifold, 0u);
  EXPECT_EQ(e.sameDirectionTwice, 0u) << "neighbouring triangles are wound consistently";
  // Euler characteristic of a sphere: V - E + F = 2.
  EXPECT_EQ(long(mesh.positions.size()) - long(e.edges) + long(mesh.triangleCount()), 2);
  double volumeSum = 0.0, worst = 0.0;
  std::size_t inward = 0;
  for (std::size_t i = 0; i < mesh.triangleCount(); ++i) {
    const auto t = mesh.triangle(i);
    const Eigen::Vector3d a = mesh.positions[t[0]].cast<double>() - kCentre;
    const Eigen::Vector3d b = mesh.positions[t[1]].cast<double>() - kCentre;
    const Eigen::Vector3d c = mesh.positions[t[2]].cast<double>() - kCentre;
    volumeSum += a.dot(b.cross(c)) / 6.0;
    if ((b - a).cross(c - a).dot(a + b + c) < 0) ++inward;
  }
  double sum = 0.0;
  for (const auto& v : mesh.positions) {
    const double off = std::abs((v.cast<double>() - kCentre).norm() - kRadius);
    worst = std::max(worst, off);
    sum += off;
  }
  EXPECT_EQ(inward, 0u) << "triangle normals point out of the sphere (to free space)";
  EXPECT_NEAR(volumeSum, 4.0 / 3.0 * kPi * std::pow(kRadius, 3), 0.01 * volumeSum);
  // Vertices interpolate linearly along one grid edge of a field that is not a Euclidean
  // distance: a little looser than the trilinear zero crossing above.
  EXPECT_LT(worst, 0.2 * kVoxel) << "vertex off the sphere by " << worst / kVoxel << " voxels";
  EXPECT_LT(sum / double(mesh.positions.size()), 0.05 * kVoxel);
}

TEST_F(TsdfSphere, RayCastDepthAndNormalsFromANewView) {
  const Eigen::Vector3d eye = kCentre + Eigen::Vector3d(0.35, -0.3, -0.7);  // not an input view
  const RigidTransform pose = lookAt(eye, kCentre);
  const CameraIntrinsics k = kinect();
  const cv::Mat truth = render(sphere(kCentre, kRadius), k, pose);
  const RayCastResult r = volume->rayCast(k, pose);
  ASSERT_EQ(r.depth.type(), CV_32FC1);
  ASSERT_EQ(r.normals.type(), CV_32FC3);
  std::size_t both = 0, missed = 0, spurious = 0, badNormal = 0, grazing = 0;
  double worst = 0.0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const float t = truth.at<float>(v, u), d = r.depth.at<float>(v, u);
      if (t > 0 && d > 0) {
        ++both;
        const Eigen::Vector3d ray = k.backproject(u, v, 1.0);
        const Eigen::Vector3d pw = pose * (d * ray);
        const Eigen::Vector3d nTrue = pose.rotation().transpose() * (pw - kCentre).normalized();
        const cv::Vec3f n = r.normals.at<cv::Vec3f>(v, u);
        const double cosAngle = nTrue.dot(Eigen::Vector3d(n[0], n[1], n[2]));
        if (cosAngle < std::cos(5.0 * kPi / 180)) ++badNormal;
        // Depth error is radial error / cos(incidence): compare where the ray meets the sphere
        // at less than 70 degrees (the rim's grazing rays magnify any error without bound).
        if (-nTrue.dot(ray.normalized()) < std::cos(70.0 * kPi / 180)) {
          ++grazing;
          continue;
        }
        worst = std::max(worst, double(std::abs(d - t)));
      } else if (t > 0) {
        ++missed;
      } else if (d > 0) {
        ++spurious;
      }
    }
  }
  ASSERT_GT(both, 50000u);
  EXPECT_LT(grazing, both / 5);
  EXPECT_LT(worst, kVoxel) << "ray cast depth off the analytic depth by " << worst << " m";
  // Only silhouette pixels (grazing rays) may disagree on hit / no hit.
  EXPECT_LT(missed + spurious, both / 100) << missed << " missed, " << spurious << " spurious";
  EXPECT_LT(badNormal, both / 100) << badNormal << " normals more than 5 degrees off";
}

// ---------------------------------------------------------------------------------------------
// Analytic plane seen from a few poses

TEST_F(TsdfSphere, VdbFileIsReadByOpenVdbWithTheSameVoxels) {
  // OpenVDB's own reader is the reference: the grids, their names and the voxels GeoMR fused.
  // Voxel (i, j, k) is centred at (i, j, k) * voxel size: OpenVDB's worldToIndexCellCentered()
  // rounds to it (its NodeCentered variant floors).
  test::TempDir dir;
  const std::string path = dir / "sphere.vdb";
  volume->writeVdb(path);
  openvdb::initialize();
  openvdb::io::File file(path);
  file.open();
  const openvdb::FloatGrid::Ptr tsdf =
      openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("tsdf"));
  const openvdb::FloatGrid::Ptr weight =
      openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("weight"));
  file.close();
  ASSERT_TRUE(tsdf && weight);
  EXPECT_NEAR(tsdf->voxelSize()[0], kVoxel, 1e-12);
  int compared = 0;
  for (const Eigen::Vector3d& d : directions(200)) {
    for (double offset : {-0.02, 0.0, 0.015}) {  // metres from the surface, inside the band
      const Eigen::Vector3d p = kCentre + (kRadius + offset) * d;
      const auto expected = volume->voxel(p);
      if (!expected) continue;
      const openvdb::Coord c =
          tsdf->transform().worldToIndexCellCentered(openvdb::Vec3d(p.x(), p.y(), p.z()));
      EXPECT_EQ(tsdf->tree().getValue(c), expected->first);
      EXPECT_EQ(weight->tree().getValue(c), expected->second);
      ++compared;
    }
  }
  EXPECT_GT(compared, 500);
}

TEST_F(TsdfSphere, VdbWriteToAFullDiskIsAnErrorAndLeavesNoFile) {
  // io::File did not report short writes: a full disk left a truncated .vdb and exit 0.
  test::TempDir dir;
  std::string msg;
  {
    const test::FileSizeLimit limit(64 * 1024);
    msg = test::inputErrorOf([&] { volume->writeVdb(dir / "full.vdb"); });
  }
  EXPECT_NE(msg.find("cannot write '" + (dir / "full.vdb") + "': File too large"),
            std::string::npos)
      << msg;
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(TsdfPlane, ZeroCrossingAndRayCastMatchThePlane) {
  const double voxel = 0.01;
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, -1.0).normalized();  // faces the cameras
  const Eigen::Vector3d p0(0.02, -0.01, 1.5);
  const double offset = n.dot(p0);
  const Scene s = plane(n, offset);
  TsdfVolumeOptions o;
  o.voxelSize = voxel;
  o.truncation = 0.04;
  o.color = false;
  TsdfVolume volume(o);
  const CameraIntrinsics k = kinect();
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d eye(0.05 * std::cos(1.3 * i), 0.04 * std::sin(1.3 * i), 0.03 * i);
    const RigidTransform pose = lookAt(eye, p0 + Eigen::Vector3d(0.02 * i, 0, 0));
    volume.integrate(render(s, k, pose), k, pose);
  }
  // Points on the plane within the views: a grid around p0 in the plane.
  const Eigen::Vector3d a = n.cross(Eigen::Vector3d::UnitY()).normalized(), b = n.cross(a);
  double worst = 0.0;
  for (int i = -10; i <= 10; ++i) {
    for (int j = -10; j <= 10; ++j) {
      const Eigen::Vector3d q = p0 + 0.03 * i * a + 0.03 * j * b;
      const auto off = crossingOffset(volume, q, -n, 3 * voxel, 0.05 * voxel);
      ASSERT_TRUE(off) << "no crossing at " << q.transpose();
      worst = std::max(worst, std::abs(*off));
    }
  }
  EXPECT_LT(worst, 0.1 * voxel) << "zero crossing off the plane by " << worst / voxel << " voxels";

  const RigidTransform view = lookAt(Eigen::Vector3d(-0.06, 0.03, 0.1), p0);
  const cv::Mat truth = render(s, k, view);
  const RayCastResult r = volume.rayCast(k, view);
  double worstDepth = 0.0, worstNormal = 0.0;
  std::size_t compared = 0;
  const Eigen::Vector3d nCam = view.rotation().transpose() * n;
  for (int v = 120; v < 360; ++v) {  // the centre of the image, inside every input view
    for (int u = 160; u < 480; ++u) {
      const float d = r.depth.at<float>(v, u), t = truth.at<float>(v, u);
      ASSERT_GT(d, 0.0f) << "no hit at pixel " << u << ", " << v;
      worstDepth = std::max(worstDepth, double(std::abs(d - t)));
      const cv::Vec3f nr = r.normals.at<cv::Vec3f>(v, u);
      worstNormal = std::max(
          worstNormal, std::acos(std::min(1.0, nCam.dot(Eigen::Vector3d(nr[0], nr[1], nr[2])))));
      ++compared;
    }
  }
  EXPECT_LT(worstDepth, voxel);
  EXPECT_LT(worstNormal * 180 / kPi, 2.0) << "degrees";
}

// ---------------------------------------------------------------------------------------------
// Slabs seen from both sides: the thick-wall artefact

struct SlabThickness {
  double front = 0, back = 0;  ///< z of the fused faces on the optical axis
};

SlabThickness fuseSlab(double zFront, double zBack, double trunc) {
  TsdfVolumeOptions o;
  o.voxelSize = 0.01;
  o.truncation = trunc;
  o.color = false;
  TsdfVolume volume(o);
  const CameraIntrinsics k = kinect();
  const Scene s = slab(zFront, zBack);
  const double mid = 0.5 * (zFront + zBack);
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d jitter(0.03 * i, -0.02 * i, 0);
    const RigidTransform front =
        lookAt(Eigen::Vector3d(0, 0, mid - 1.0) + jitter, Eigen::Vector3d(0, 0, mid) + jitter);
    const RigidTransform back =
        lookAt(Eigen::Vector3d(0, 0, mid + 1.0) - jitter, Eigen::Vector3d(0, 0, mid) - jitter);
    volume.integrate(render(s, k, front), k, front);
    volume.integrate(render(s, k, back), k, back);
  }
  const RigidTransform front = lookAt({0, 0, mid - 1.0}, {0, 0, mid});
  const RigidTransform back = lookAt({0, 0, mid + 1.0}, {0, 0, mid});
  const RayCastResult rf = volume.rayCast(k, front), rb = volume.rayCast(k, back);
  SlabThickness t;
  t.front = mid - 1.0 + rf.depth.at<float>(240, 320);
  t.back = mid + 1.0 - rb.depth.at<float>(240, 320);
  return t;
}

TEST(TsdfSlab, ThickSlabKeepsBothFacesExactly) {
  // 12 cm > 2 truncation widths: the two bands do not overlap.
  const SlabThickness t = fuseSlab(1.0, 1.12, 0.04);
  EXPECT_NEAR(t.front, 1.0, 0.001);
  EXPECT_NEAR(t.back, 1.12, 0.001);
}

TEST(TsdfSlab, ThinWallIsThinnerThanTwoTruncationWidths) {
  // A 2 cm wall seen from both sides: averaging the two bands moves each face outwards by up to
  // the wall thickness (inherent to TSDF averaging), but the wall must stay closed and thinner
  // than 2 truncation widths.
  const double trunc = 0.04;
  const SlabThickness t = fuseSlab(1.0, 1.02, trunc);
  const double thickness = t.back - t.front;
  EXPECT_GE(thickness, 0.02 - 0.005) << "the wall must not be eroded";
  EXPECT_LT(thickness, 2 * trunc) << "thick-wall artefact: " << thickness << " m";
  EXPECT_LT(t.front, 1.0 + 0.005);
  EXPECT_GT(t.back, 1.02 - 0.005);
}

// ---------------------------------------------------------------------------------------------
// Pruning, memory and incremental meshing

TEST(TsdfVolumeState, MemoryGrowsWithTheSurfaceAndPruneRemovesWeakVoxels) {
  TsdfVolumeOptions o;
  o.minWeight = 2.0f;
  o.angleWeighting = false;  // weights count frames
  TsdfVolume volume(o);
  const CameraIntrinsics k = kinect();
  const Scene s = plane(Eigen::Vector3d(0, 0, -1), -1.5);  // z = 1.5 facing the camera
  const RigidTransform a = lookAt({0, 0, 0}, {0, 0, 1});
  volume.integrate(render(s, k, a), k, a);
  const TsdfMemoryStats one = volume.memoryStats();
  // The band of a 1.5 m wide field of view: about (1.83 m x 1.37 m) x (2 x 4 cm) / (1 cm)^3
  // voxels, allocated in whole 8^3 blocks; nothing near the camera or behind the band.
  const double bandVoxels = (640 * 1.5 / 525) * (480 * 1.5 / 525) * 0.08 / 1e-6;
  EXPECT_GT(double(one.activeVoxels), 0.8 * bandVoxels);
  EXPECT_LT(double(one.blocks) * 512, 4.0 * bandVoxels);
  EXPECT_GT(one.bytes, one.activeVoxels * 4 * 2);
  EXPECT_FALSE(volume.voxel({0, 0, 0.5}).has_value()) << "free space far in front stays empty";
  ASSERT_TRUE(volume.voxel({0, 0, 1.5}).has_value());
  EXPECT_NEAR(volume.voxel({0, 0, 1.5})->first, 0.0f, 0.001f);

  // A second view shifted sideways: only the overlap reaches weight 2.
  const RigidTransform b = lookAt({0.8, 0, 0}, {0.8, 0, 1});
  volume.integrate(render(s, k, b), k, b);
  const Mesh before = volume.extractMesh();
  ASSERT_FALSE(before.empty());
  // View a sees x in [-0.91, 0.91] m on the wall, view b [-0.11, 1.71] m: only the overlap has
  // weight 2.
  for (const auto& p : before.positions) {
    ASSERT_GT(p.x(), -0.114f - 0.02f);
    ASSERT_LT(p.x(), 0.914f + 0.02f);
  }
  const TsdfMemoryStats beforePrune = volume.memoryStats();
  const std::size_t removed = volume.prune();
  const TsdfMemoryStats after = volume.memoryStats();
  EXPECT_EQ(after.activeVoxels + removed, beforePrune.activeVoxels);
  EXPECT_GT(removed, beforePrune.activeVoxels / 4);
  EXPECT_LT(after.blocks, beforePrune.blocks);
  EXPECT_LT(after.bytes, beforePrune.bytes);
  ASSERT_TRUE(volume.voxel({0.4, 0, 1.5}).has_value()) << "the overlap stays";
  EXPECT_FLOAT_EQ(volume.voxel({0.4, 0, 1.5})->second, 2.0f);
  EXPECT_FALSE(volume.voxel({-0.6, 0, 1.5}).has_value()) << "seen once: pruned";
}

TEST(TsdfVolumeState, IncrementalMeshEqualsAFreshExtraction) {
  TsdfVolumeOptions o;
  const CameraIntrinsics k = kinect();
  const Scene s = sphere({0, 0, 1.2}, 0.3);
  TsdfVolume incremental(o), fresh(o);
  const RigidTransform p1 = lookAt({0, 0, 0}, {0, 0, 1.2});
  const RigidTransform p2 = lookAt({0.6, 0, 0.3}, {0, 0, 1.2});
  const cv::Mat d1 = render(s, k, p1), d2 = render(s, k, p2);
  incremental.integrate(d1, k, p1);
  const Mesh first = incremental.extractMesh();
  incremental.integrate(d2, k, p2);
  const Mesh second = incremental.extractMesh();
  fresh.integrate(d1, k, p1);
  fresh.integrate(d2, k, p2);
  const Mesh reference = fresh.extractMesh();
  EXPECT_GT(second.triangleCount(), first.triangleCount());
  ASSERT_EQ(second.triangleCount(), reference.triangleCount());
  ASSERT_EQ(second.positions.size(), reference.positions.size());
  // Same chunks in the same order: identical meshes.
  for (std::size_t i = 0; i < reference.positions.size(); ++i) {
    ASSERT_LT((second.positions[i] - reference.positions[i]).norm(), 1e-6f) << i;
  }
  EXPECT_EQ(second.indices, reference.indices);
}

// ---------------------------------------------------------------------------------------------
// Real data: the bundled 16 frames of 7-Scenes redkitchen

/// Hits of a ray with a mesh, through a uniform grid of triangle lists (cell 2 cm).
class MeshRayIntersector {
 public:
  explicit MeshRayIntersector(const Mesh& mesh) : mMesh(mesh) {
    for (std::uint32_t t = 0; t < mesh.triangleCount(); ++t) {
      Eigen::Vector3f lo = mesh.positions[mesh.triangle(t)[0]], hi = lo;
      for (int i = 1; i < 3; ++i) {
        lo = lo.cwiseMin(mesh.positions[mesh.triangle(t)[i]]);
        hi = hi.cwiseMax(mesh.positions[mesh.triangle(t)[i]]);
      }
      // Inflated by half the sampling step of hits(), so that the sample nearest to a hit
      // point always finds the triangle.
      const Eigen::Vector3i a = cell(lo.array() - 0.25f * kCell),
                            b = cell(hi.array() + 0.25f * kCell);
      for (int x = a.x(); x <= b.x(); ++x)
        for (int y = a.y(); y <= b.y(); ++y)
          for (int z = a.z(); z <= b.z(); ++z) mCells[key({x, y, z})].push_back(t);
    }
  }
  /// (distance, front-facing) of every hit within [0, maxT], sorted by distance.
  std::vector<std::pair<double, bool>> hits(const Eigen::Vector3d& o, const Eigen::Vector3d& dir,
                                            double maxT) const {
    std::vector<std::pair<double, bool>> out;
    std::vector<std::uint32_t> seen;
    for (double t = 0.0; t <= maxT; t += 0.5 * kCell) {
      const auto it = mCells.find(key(cell((o + t * dir).cast<float>().array())));
      if (it == mCells.end()) continue;
      for (std::uint32_t tri : it->second) {
        if (std::find(seen.begin(), seen.end(), tri) != seen.end()) continue;
        seen.push_back(tri);
        const Eigen::Vector3d a = mMesh.positions[mMesh.triangle(tri)[0]].cast<double>();
        const Eigen::Vector3d b = mMesh.positions[mMesh.triangle(tri)[1]].cast<double>();
        const Eigen::Vector3d c = mMesh.positions[mMesh.triangle(tri)[2]].cast<double>();
        // Moller-Trumbore.
        const Eigen::Vector3d e1 = b - a, e2 = c - a, p = dir.cross(e2);
        const double det = e1.dot(p);
        if (std::abs(det) < 1e-14) continue;
        const Eigen::Vector3d s = o - a;
        const double u = s.dot(p) / det;
        if (u < 0 || u > 1) continue;
        const Eigen::Vector3d q = s.cross(e1);
        const double v = dir.dot(q) / det;
        if (v < 0 || u + v > 1) continue;
        const double hit = e2.dot(q) / det;
        if (hit > 0 && hit <= maxT) out.emplace_back(hit, e1.cross(e2).dot(dir) < 0);
      }
    }
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  static constexpr float kCell = 0.02f;
  static Eigen::Vector3i cell(const Eigen::Array3f& p) { return (p / kCell).floor().cast<int>(); }
  static std::uint64_t key(const Eigen::Vector3i& c) {
    return (std::uint64_t(c.x() + (1 << 20)) << 42) | (std::uint64_t(c.y() + (1 << 20)) << 21) |
           std::uint64_t(c.z() + (1 << 20));
  }
  const Mesh& mMesh;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> mCells;
};

TEST(TsdfRealData, SevenScenesMeshIsManifoldAndWallsAreThin) {
  auto source = openSource(test::sevenScenesDir());
  TsdfVolumeOptions o;
  o.voxelSize = 0.01;
  o.truncation = 0.04;
  TsdfVolume volume(o);
  std::optional<RgbdFrame> first;
  while (auto frame = source->next()) {
    ASSERT_TRUE(frame->cameraToWorld);
    volume.integrate(frame->depth, frame->depthIntrinsics,
                     *frame->cameraToWorld * frame->depthToColor, frame->color);
    if (!first) first = *frame;
  }
  EXPECT_EQ(volume.framesIntegrated(), 16u);
  const Mesh mesh = volume.extractMesh();
  ASSERT_GT(mesh.triangleCount(), 50000u);
  ASSERT_TRUE(mesh.hasColors());
  const EdgeCounts e = countEdges(mesh);
  EXPECT_EQ(e.nonManifold, 0u) << "no edge is shared by more than two triangles";
  EXPECT_EQ(e.sameDirectionTwice, 0u) << "consistent winding";
  SCOPED_TRACE(std::to_string(e.boundary) + " of " + std::to_string(e.edges) + " edges open");

  // Along rays of the first camera: the first mesh hit agrees with the ray cast, and where a
  // ray leaves the surface again (a back face) the wall is thinner than 2 truncation widths.
  const CameraIntrinsics k = first->depthIntrinsics;
  const RigidTransform pose = *first->cameraToWorld * first->depthToColor;
  const RayCastResult cast = volume.rayCast(k, pose);
  const MeshRayIntersector intersector(mesh);
  const cv::Mat& raw = first->depth;
  std::size_t rays = 0, agree = 0, withBackFace = 0, thick = 0, measured = 0, covered = 0;
  for (int v = 4; v < k.height; v += 12) {
    for (int u = 4; u < k.width; u += 12) {
      const Eigen::Vector3d rayCam = k.backproject(u, v, 1.0);
      const Eigen::Vector3d dir = pose.rotation() * rayCam.normalized();
      const auto h = intersector.hits(pose.translation(), dir, 4.5);
      // Watertight where seen: a pixel whose raw depth is valid and smooth around it (5 x 5
      // within 2 cm: no depth edge) meets the mesh near that depth.
      const float d = raw.at<float>(v, u);
      // Away from the image border, where the band lacks the neighbours interpolation needs.
      const bool inside = u >= 16 && v >= 16 && u < k.width - 16 && v < k.height - 16;
      if (inside && d > 0.0f) {
        double lo = d, hi = d;
        for (int dv = -2; dv <= 2; ++dv) {
          for (int du = -2; du <= 2; ++du) {
            const float n = raw.at<float>(v + dv, u + du);
            lo = std::min<double>(lo, n > 0 ? n : 0.0);
            hi = std::max<double>(hi, n);
          }
        }
        if (lo > 0.0 && hi - lo < 0.02) {
          ++measured;
          if (!h.empty() && h.front().second &&
              std::abs(h.front().first / rayCam.norm() - d) < 0.03) {
            ++covered;
          }
        }
      }
      if (h.empty() || !h.front().second) continue;  // nothing seen, or a back face first
      ++rays;
      const double firstZ = h.front().first / rayCam.norm();
      const float castZ = cast.depth.at<float>(v, u);
      if (castZ > 0 && std::abs(castZ - firstZ) < o.voxelSize) ++agree;
      for (std::size_t i = 1; i < h.size(); ++i) {
        if (h[i].second) continue;
        ++withBackFace;
        if (h[i].first - h.front().first >= 2 * o.truncation) ++thick;
        break;
      }
    }
  }
  ASSERT_GT(measured, 500u);
  EXPECT_GT(double(covered), 0.97 * double(measured))
      << covered << " of " << measured << " smooth measured pixels meet the mesh";
  ASSERT_GT(rays, 1000u);
  EXPECT_GT(double(agree), 0.95 * double(rays)) << agree << " of " << rays;
  EXPECT_EQ(thick, 0u) << "walls thicker than 2 truncation widths";
  // The scene is seen from one side only: a back face right behind the first surface would be
  // the back of the truncation band meshed as a surface.
  EXPECT_LT(double(withBackFace), 0.02 * double(rays)) << withBackFace << " of " << rays;
}

}  // namespace
}  // namespace geomr
