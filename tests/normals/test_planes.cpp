// Plane detection, refinement, tracking and plane-blended normals against analytic scenes.

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/normals/normal_blending.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/normals/plane_blended_normals.hpp"
#include "geomr/normals/plane_detection.hpp"
#include "geomr/normals/plane_tracker.hpp"
#include "geomr/sources/synthetic_source.hpp"

namespace geomr {
namespace {

constexpr double kPi = 3.14159265358979323846;

double angleDeg(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::atan2(cv::norm(a.cross(b)), a.dot(b)) * 180.0 / kPi;
}
double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

CameraIntrinsics camera(int w = 320, int h = 240) {
  return CameraIntrinsics::fromFocal(w, h, 585.0 * w / 640, 585.0 * w / 640, w / 2.0, h / 2.0);
}

/// World up (-Y) and the table top of synth://table (the plane y = -0.75) in a camera frame.
Plane tableTopInCamera(const RigidTransform& cameraToWorld) {
  Plane world;
  world.normal = Eigen::Vector3d(0, -1, 0);
  world.offset = -0.75;  // y = -0.75: dot((0,-1,0), p) - 0.75 = 0
  world.centroid = Eigen::Vector3d(0, -0.75, 0);
  return world.transformed(cameraToWorld.inverse());
}

/// The synthetic table scene at 320 x 240 seen from 1.8 m, 1.5 m high: `frames` views 10 degrees
/// apart on an arc around the table (one frame: straight on).
SyntheticSource tableSource(bool noise, std::uint64_t seed = 1, int frames = 1) {
  const CameraIntrinsics k = camera();
  SyntheticSourceOptions o;
  o.frames = frames;
  o.width = k.width;
  o.height = k.height;
  o.focal = k.fx;
  o.seed = seed;
  o.noise.enabled = noise;
  o.distance = 1.8;
  o.cameraHeight = 1.5;
  o.sweepDeg = 10.0 * (frames - 1);
  return SyntheticSource(o);
}

RgbdFrame tableFrame(bool noise, std::uint64_t seed = 1) {
  return tableSource(noise, seed).read(0);
}

PlaneDetectionOptions smallImageOptions() {
  PlaneDetectionOptions o;
  o.minInliers = 1500;  // 320 x 240: a quarter of the 640 x 480 default area
  return o;
}

/// The detected plane closest in orientation to `truth` and its angle to it.
std::pair<const Plane*, double> closest(const std::vector<Plane>& planes, const Plane& truth) {
  const Plane* best = nullptr;
  double bestAngle = 180.0;
  for (const Plane& p : planes) {
    const double a = angleDeg(p.normal, truth.normal);
    if (a < bestAngle && std::abs(p.offset - truth.offset) < 0.1) best = &p, bestAngle = a;
  }
  return {best, bestAngle};
}

TEST(PlaneFit, HuberRefinementIgnoresOutliersThatTiltLeastSquares) {
  // 2000 points on z = 2 - 0.3 x (normal tilted ~16.7 deg), 2 mm noise, plus 25 % outliers
  // 5-30 cm in front of the plane (clutter).
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  std::uniform_real_distribution<float> uni(-0.5f, 0.5f), off(0.05f, 0.3f);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < 2000; ++i) {
    const float x = uni(rng), y = uni(rng);
    float z = 2.0f - 0.3f * x + noise(rng);
    if (i % 4 == 0) z -= off(rng) * (x > 0 ? 1.0f : 0.2f);
    points.emplace_back(x, y, z);
  }
  // n . p + d = 0 with d = 2 / |n|, towards the camera.
  const Eigen::Vector3d truth = Eigen::Vector3d(-0.3, 0.0, -1.0).normalized();
  const double truthOffset = 2.0 / std::sqrt(1.09);

  const Plane ls = fitPlaneLeastSquares(points);
  const Plane huber = refinePlane(points, ls, RobustLoss::Huber, 0.005);
  const Plane cauchy = refinePlane(points, ls, RobustLoss::Cauchy, 0.005);
  EXPECT_GT(angleDeg(ls.normal, truth), 1.0) << "the outliers should bias least squares";
  EXPECT_LT(angleDeg(huber.normal, truth), 0.5);
  EXPECT_LT(angleDeg(cauchy.normal, truth), 0.3);
  EXPECT_NEAR(cauchy.offset, truthOffset, 0.005);
  EXPECT_GT(huber.offset, 0.0);  // oriented towards the camera
}

TEST(PlaneFit, TooFewPointsAreRefused) {
  EXPECT_THROW(fitPlaneLeastSquares({{0, 0, 1}, {1, 0, 1}}), InputError);
  Plane initial;
  const Plane same = refinePlane({{0, 0, 1}}, initial, RobustLoss::Huber, 0.01);
  EXPECT_EQ(same.normal, initial.normal);
}

TEST(PlaneDetection, FindsFloorAndTableOfAnExactScene) {
  const RgbdFrame f = tableFrame(false);
  const PlaneDetection d = detectPlanes(f.depth, f.depthIntrinsics, smallImageOptions());
  ASSERT_GE(d.planes.size(), 2u);
  const Plane table = tableTopInCamera(*f.cameraToWorld);
  Plane floor;
  floor.normal = Eigen::Vector3d(0, -1, 0);
  floor.offset = 0.0;
  floor = floor.transformed(f.cameraToWorld->inverse());
  for (const Plane& truth : {table, floor}) {
    const auto [found, angle] = closest(d.planes, truth);
    ASSERT_NE(found, nullptr);
    EXPECT_LT(angle, 0.05);
    EXPECT_NEAR(found->offset, truth.offset, 0.002);
  }
  // Labels: every labelled pixel lies within the band of its plane.
  const CameraIntrinsics& k = f.depthIntrinsics;
  const PlaneDetectionOptions o = smallImageOptions();
  for (int v = 0; v < k.height; v += 3) {
    for (int u = 0; u < k.width; u += 3) {
      const int l = d.labels.at<int>(v, u);
      if (l < 0) continue;
      const float z = f.depth.at<float>(v, u);
      const Eigen::Vector3d p = k.backproject(u, v, z);
      EXPECT_LT(std::abs(d.planes[l].distance(p)), o.labelBase + o.labelPerMetre2 * z * z);
    }
  }
}

TEST(PlaneDetection, KinectNoiseTableWithinHalfDegree) {
  const RgbdFrame f = tableFrame(true);
  const PlaneDetection d = detectPlanes(f.depth, f.depthIntrinsics, smallImageOptions());
  const auto [found, angle] = closest(d.planes, tableTopInCamera(*f.cameraToWorld));
  ASSERT_NE(found, nullptr);
  EXPECT_LT(angle, 0.5);
  std::cout << "[planes] noisy table top normal error " << angle << " deg, " << d.planes.size()
            << " planes, " << d.detectMs << " ms\n";
}

TEST(PlaneDetection, NoValidDepthGivesNoPlanes) {
  const CameraIntrinsics k = camera();
  const cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  const PlaneDetection d = detectPlanes(depth, k, smallImageOptions());
  EXPECT_TRUE(d.planes.empty());
  EXPECT_EQ(cv::countNonZero(d.labels != -1), 0);
  PlaneDetectionOptions bad;
  bad.downsample = 0;
  EXPECT_THROW(detectPlanes(depth, k, bad), PreconditionError);
}

TEST(PlaneTracker, StaticSequenceKeepsIdAndNormalWithinPointTwoDegrees) {
  PlaneTrackerOptions o;
  o.detection = smallImageOptions();
  o.detectEvery = 3;
  PlaneTracker tracker(o);
  int tableId = -1;
  Eigen::Vector3d first;
  const Plane truth = tableTopInCamera(*tableFrame(false).cameraToWorld);
  for (int i = 0; i < 10; ++i) {
    const RgbdFrame f = tableFrame(true, 100 + i);  // same pose, new noise
    const PlaneDetection d = tracker.update(f.depth, f.depthIntrinsics);
    const auto [found, angle] = closest(d.planes, truth);
    ASSERT_NE(found, nullptr) << "frame " << i;
    if (i == 0) {
      tableId = found->id;
      first = found->normal;
    }
    EXPECT_EQ(found->id, tableId) << "frame " << i;
    EXPECT_LT(angleDeg(found->normal, first), 0.2) << "frame " << i;
    EXPECT_LT(angle, 0.5) << "frame " << i;
  }
}

TEST(PlaneTracker, PosesCarryAPlaneIntoFramesWithoutDetection) {
  PlaneTrackerOptions o;
  o.detection = smallImageOptions();
  o.detectEvery = 1000;  // detect on the first frame only
  PlaneTracker tracker(o);
  int tableId = -1;
  SyntheticSource orbit = tableSource(true, 1, 5);  // the camera orbits 40 deg
  for (int i = 0; i < 5; ++i) {
    const RgbdFrame f = orbit.read(i);
    const PlaneDetection d = tracker.update(f.depth, f.depthIntrinsics, f.cameraToWorld);
    const auto [found, angle] = closest(d.planes, tableTopInCamera(*f.cameraToWorld));
    ASSERT_NE(found, nullptr) << "frame " << i;
    if (i == 0) tableId = found->id;
    EXPECT_EQ(found->id, tableId);
    EXPECT_LT(angle, 0.5) << "frame " << i;
    EXPECT_GT(found->inliers, 5000u) << "the carried plane labels its pixels";
  }
  EXPECT_THROW(tracker.update(tableFrame(true).depth, camera()), PreconditionError);
}

TEST(NormalBlending, AngleWeightedSnapsAgreeingNormalsAndKeepsSideFaces) {
  const cv::Vec3f plane(0, -1, 0);
  const auto tilted = [](double deg) {
    const double a = deg * kPi / 180.0;
    return cv::Vec3f(static_cast<float>(std::sin(a)), static_cast<float>(-std::cos(a)), 0.0f);
  };
  cv::Mat normals(1, 4, CV_32FC3), reference(1, 4, CV_32FC3);
  normals.at<cv::Vec3f>(0, 0) = tilted(2.0);         // noise on the plane
  normals.at<cv::Vec3f>(0, 1) = tilted(40.0);        // real structure (a bump's flank)
  normals.at<cv::Vec3f>(0, 2) = cv::Vec3f(1, 0, 0);  // a box side face standing on the plane
  normals.at<cv::Vec3f>(0, 3) = tilted(2.0);         // no reference here
  for (int i = 0; i < 3; ++i) reference.at<cv::Vec3f>(0, i) = plane;
  reference.at<cv::Vec3f>(0, 3) = cv::Vec3f(0, 0, 0);
  NormalBlendingOptions o;
  o.exponent = 12.0f;
  const cv::Mat out = blendNormals(normals, reference, o);
  // w = cos(2 deg)^12 = 0.9927: the result lies at (1 - w)-ish of the way, below 0.02 deg.
  EXPECT_LT(angleDeg(cv::Vec3d(out.at<cv::Vec3f>(0, 0)), cv::Vec3d(plane)), 0.02);
  // w = cos(40 deg)^12 = 0.041: the structure normal moves by under 2 deg.
  EXPECT_LT(angleDeg(cv::Vec3d(out.at<cv::Vec3f>(0, 1)), cv::Vec3d(tilted(40.0))), 2.0);
  EXPECT_EQ(out.at<cv::Vec3f>(0, 2), cv::Vec3f(1, 0, 0));  // w = 0: unchanged
  EXPECT_EQ(out.at<cv::Vec3f>(0, 3), normals.at<cv::Vec3f>(0, 3));
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(cv::norm(out.at<cv::Vec3f>(0, i)), 1.0, 1e-5);
  o.mode = BlendMode::None;
  EXPECT_EQ(cv::norm(blendNormals(normals, reference, o), normals, cv::NORM_INF), 0.0);
  EXPECT_THROW(blendNormals(normals, cv::Mat(1, 3, CV_32FC3), o), PreconditionError);
  o.exponent = -1.0f;
  EXPECT_THROW(blendNormals(normals, reference, o), PreconditionError);
}

TEST(NormalBlending, LabelledPlanesMatchTheFormulaPerPixel) {
  // Random unit normals (some zero) against two planes, labels -1 / 0 / 1 / out of range, a snap
  // mask, an integer and a fractional exponent; 37 columns so that rows end in a partial group of
  // SIMD lanes. Expected: the documented formula evaluated per pixel in double.
  cv::RNG rng(3);
  cv::Mat normals(9, 37, CV_32FC3), labels(9, 37, CV_32SC1), snap(9, 37, CV_8UC1);
  for (int v = 0; v < normals.rows; ++v) {
    for (int u = 0; u < normals.cols; ++u) {
      cv::Vec3d n(rng.uniform(-0.6, 0.6), rng.uniform(-1.0, -0.2), rng.uniform(-0.6, 0.6));
      normals.at<cv::Vec3f>(v, u) =
          (u + v) % 11 == 0 ? cv::Vec3f(0, 0, 0) : cv::Vec3f(n / cv::norm(n));
      labels.at<int>(v, u) = rng.uniform(-1, 3);  // 2: no such plane
      snap.at<uchar>(v, u) = (u * 7 + v) % 5 == 0 ? 255 : 0;
    }
  }
  std::vector<Plane> planes(2);
  planes[0].normal = Eigen::Vector3d(0, -1, 0);
  planes[1].normal = Eigen::Vector3d(0.2, -0.9, 0.1).normalized();
  for (const float exponent : {12.0f, 2.5f}) {
    NormalBlendingOptions o;
    o.exponent = exponent;
    const cv::Mat out = blendNormals(normals, labels, planes, o, snap);
    double maxDeg = 0.0;
    for (int v = 0; v < normals.rows; ++v) {
      for (int u = 0; u < normals.cols; ++u) {
        const cv::Vec3d n(normals.at<cv::Vec3f>(v, u));
        const int l = labels.at<int>(v, u);
        cv::Vec3d expected = n;
        if (cv::norm(n) > 0.5 && l >= 0 && l < 2) {
          const cv::Vec3d r(planes[l].normal.x(), planes[l].normal.y(), planes[l].normal.z());
          const double c = n.dot(r);
          if (snap.at<uchar>(v, u)) {
            expected = r;
          } else if (c > 0.0) {
            const double w = std::pow(c, exponent);
            expected = (r * w + n * (1.0 - w)) * (1.0 / cv::norm(r * w + n * (1.0 - w)));
          }
        }
        const cv::Vec3d got(out.at<cv::Vec3f>(v, u));
        if (cv::norm(expected) == 0.0) {
          EXPECT_EQ(cv::norm(got), 0.0) << u << ", " << v;
        } else {
          maxDeg = std::max(maxDeg, angleDeg(got, expected));
        }
      }
    }
    EXPECT_LT(maxDeg, 0.01) << "exponent " << exponent;
  }
}

TEST(PlaneBlendedNormals, ResultsTheCallerKeepsAreNotOverwritten) {
  // The stage reuses a Result's buffers once released; a Result still held must keep its values,
  // and a copy of the stage must give the same results as the original on the same frames.
  SyntheticSource source = tableSource(true, 5, 3);
  const CameraIntrinsics k = camera();
  PlaneBlendedNormalsOptions options;
  options.planes.detection = smallImageOptions();
  PlaneBlendedNormals stage(options);
  const RgbdFrame f0 = source.read(0), f1 = source.read(1), f2 = source.read(2);
  const PlaneBlendedNormals::Result kept = stage.process(f0.depth, k, f0.cameraToWorld);
  const cv::Mat keptNormals = kept.normals.clone(), keptDepthNormals = kept.depthNormals.clone();
  PlaneBlendedNormals copy = stage;
  for (const RgbdFrame* f : {&f1, &f2}) {
    const PlaneBlendedNormals::Result a = stage.process(f->depth, k, f->cameraToWorld);
    const PlaneBlendedNormals::Result b = copy.process(f->depth, k, f->cameraToWorld);
    EXPECT_EQ(cv::norm(a.normals, b.normals, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(a.planes.labels, b.planes.labels, cv::NORM_INF), 0.0);
  }
  EXPECT_EQ(cv::norm(kept.normals, keptNormals, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(kept.depthNormals, keptDepthNormals, cv::NORM_INF), 0.0);
}

TEST(NormalBlending, RnmMovesTheLocalMeanOntoTheReferenceAndKeepsDetail) {
  // A uniformly tilted patch (mean = its normal) with one detail pixel tilted 10 deg more.
  const auto tilted = [](double deg) {
    const double a = deg * kPi / 180.0;
    return cv::Vec3f(static_cast<float>(std::sin(a)), 0.0f, static_cast<float>(-std::cos(a)));
  };
  cv::Mat normals(21, 21, CV_32FC3, cv::Scalar::all(0)), reference(21, 21, CV_32FC3);
  normals.setTo(cv::Scalar(tilted(5.0)[0], tilted(5.0)[1], tilted(5.0)[2]));
  normals.at<cv::Vec3f>(10, 10) = tilted(15.0);
  reference.setTo(cv::Scalar(0, 0, -1));
  NormalBlendingOptions o;
  o.mode = BlendMode::Rnm;
  o.rnmRadius = 10;
  const cv::Mat out = blendNormals(normals, reference, o);
  EXPECT_LT(angleDeg(cv::Vec3d(out.at<cv::Vec3f>(0, 0)), {0, 0, -1}), 0.6);
  // The detail keeps its ~10 deg relative to the (nearly exact) base.
  EXPECT_NEAR(angleDeg(cv::Vec3d(out.at<cv::Vec3f>(10, 10)), {0, 0, -1}), 10.0, 0.6);
}

TEST(NormalBlending, ProxyMeshGivesItsFaceNormalWhereTheDepthAgrees) {
  const CameraIntrinsics k = camera(64, 48);
  // A quad at z = 1 m facing the camera, covering the image centre.
  Mesh mesh;
  mesh.positions = {
      {-0.2f, -0.2f, 1.0f}, {0.2f, -0.2f, 1.0f}, {0.2f, 0.2f, 1.0f}, {-0.2f, 0.2f, 1.0f}};
  mesh.indices = {0, 1, 2, 0, 2, 3};
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(1.005f));
  depth(cv::Rect(0, 0, 32, 48)).setTo(1.5f);  // left half: something else, 0.5 m behind
  const cv::Mat ref = proxyMeshNormalImage(mesh, depth, k, RigidTransform::identity(), 0.02);
  EXPECT_EQ(ref.at<cv::Vec3f>(24, 36), cv::Vec3f(0, 0, -1));  // inside, depth agrees
  EXPECT_EQ(ref.at<cv::Vec3f>(24, 28), cv::Vec3f(0, 0, 0));   // inside, depth disagrees
  EXPECT_EQ(ref.at<cv::Vec3f>(2, 2), cv::Vec3f(0, 0, 0));     // outside
  mesh.indices.insert(mesh.indices.end(), {0, 1, 9});         // vertex 9 does not exist
  EXPECT_THROW(proxyMeshNormalImage(mesh, depth, k, RigidTransform::identity()), PreconditionError);
}

}  // namespace
}  // namespace geomr
