// Depth-to-colour mapping (docs/design.md section 3 step 1) and the common field of view
// (docs/design.md section 3 step 2).
//
// The synthetic tests ray-cast an analytic scene (planes and boxes) from both cameras, so every
// expectation comes from geometry, not from the code under test: the depth image is the scene seen
// by the depth camera, and the colour camera's ray-cast is the depth the mapping must reproduce.

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Box {
  Eigen::Vector3d lo, hi;
};

/// Records a number in the test report (--gtest_output=xml), 6 significant digits.
void record(const std::string& key, double value) {
  std::ostringstream s;
  s << value;
  ::testing::Test::RecordProperty(key, s.str());
}

/// Planes n . p = d and axis-aligned boxes in the depth camera frame.
struct Scene {
  struct Plane {
    Eigen::Vector3d n;
    double d;
  };
  std::vector<Plane> planes;
  std::vector<Box> boxes;

  /// Ray parameter s > 0 of the first hit of o + s dir (kInf if none); `id` is 0 for no hit,
  /// 1 + i for plane i, 100 + i for box i.
  double hit(const Eigen::Vector3d& o, const Eigen::Vector3d& dir, int& id) const {
    double best = kInf;
    id = 0;
    for (std::size_t i = 0; i < planes.size(); ++i) {
      const double denom = planes[i].n.dot(dir);
      if (std::abs(denom) < 1e-12) continue;
      const double s = (planes[i].d - planes[i].n.dot(o)) / denom;
      if (s > 0.0 && s < best) {
        best = s;
        id = 1 + static_cast<int>(i);
      }
    }
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      // Slab method (Kay and Kajiya 1986).
      double tNear = -kInf, tFar = kInf;
      for (int a = 0; a < 3; ++a) {
        if (std::abs(dir[a]) < 1e-15) {
          if (o[a] < boxes[i].lo[a] || o[a] > boxes[i].hi[a]) tNear = kInf;
          continue;
        }
        double t1 = (boxes[i].lo[a] - o[a]) / dir[a], t2 = (boxes[i].hi[a] - o[a]) / dir[a];
        if (t1 > t2) std::swap(t1, t2);
        tNear = std::max(tNear, t1);
        tFar = std::min(tFar, t2);
      }
      if (tNear <= tFar && tNear > 0.0 && tNear < best) {
        best = tNear;
        id = 100 + static_cast<int>(i);
      }
    }
    return best;
  }
};

/// The scene as the depth camera sees it: z along its optical axis per pixel (0 where nothing is
/// hit), and the id of the surface per pixel.
cv::Mat renderDepth(const Scene& scene, const CameraIntrinsics& k, cv::Mat* ids = nullptr) {
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  if (ids) ids->create(k.height, k.width, CV_32SC1);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      int id;
      const double s = scene.hit(Eigen::Vector3d::Zero(), k.backproject(u, v, 1.0), id);
      depth.at<float>(v, u) = std::isfinite(s) ? static_cast<float>(s) : 0.0f;
      if (ids) ids->at<int>(v, u) = id;
    }
  }
  return depth;
}

/// What the colour camera sees at pixel (x, y): colour-frame z of the first surface (kInf for
/// none) and its id. Also tells whether the depth camera sees that same point (not occluded).
struct ColourHit {
  double z = kInf;
  int id = 0;
  bool seenByDepth = false;
};

ColourHit castColour(const Scene& scene, const CameraIntrinsics& colour,
                     const CameraIntrinsics& depthK, const RigidTransform& depthToColor, double x,
                     double y) {
  const RigidTransform colorToDepth = depthToColor.inverse();
  const Eigen::Vector3d rayColour = colour.backproject(x, y, 1.0);  // z = 1
  const Eigen::Vector3d origin = colorToDepth.translation();
  const Eigen::Vector3d dir = colorToDepth.rotation() * rayColour;
  ColourHit hit;
  const double s = scene.hit(origin, dir, hit.id);
  if (!std::isfinite(s)) return hit;
  hit.z = s;  // the colour-frame point is s * rayColour, whose z is s
  const Eigen::Vector3d p = origin + s * dir;
  if (p.z() > 0.0) {
    const Eigen::Vector2d uv = depthK.project(p);
    if (uv.x() > -0.5 && uv.y() > -0.5 && uv.x() < depthK.width - 0.5 &&
        uv.y() < depthK.height - 0.5) {
      int id;
      const double sd = scene.hit(Eigen::Vector3d::Zero(), p / p.z(), id);
      hit.seenByDepth = std::abs(sd - p.z()) < 1e-6;
    }
  }
  return hit;
}

CameraIntrinsics depthCamera() {
  CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 575.0, 577.0, 318.7, 241.2);
  k.distortion = {-0.06, 0.12, 0.0012, -0.0009, -0.05};
  return k;
}

CameraIntrinsics colourCamera() {
  CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 522.0, 523.5, 323.4, 246.1);
  k.distortion = {0.15, -0.35, 0.0008, 0.0011, 0.2};
  return k;
}

/// A 4 cm mostly horizontal baseline with a rotation of about 0.7 degrees.
RigidTransform smallBaseline() {
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.012, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  return RigidTransform(r, Eigen::Vector3d(-0.04, 0.004, 0.002));
}

/// A plane tilted by about 20 degrees 3 m away and a box in front of it.
Scene tiltedPlaneAndBox() {
  Scene scene;
  const Eigen::Vector3d n = Eigen::Vector3d(0.25, -0.2, -1.0).normalized();
  scene.planes.push_back({n, n.dot(Eigen::Vector3d(0, 0, 3.0))});
  scene.boxes.push_back({{-0.35, -0.25, 1.4}, {0.15, 0.2, 1.8}});
  return scene;
}

/// True when every pixel within `radius` of (x, y) sees surface `id` from the colour camera and
/// that surface point is seen by the depth camera too: away from edges, shadows and borders.
bool interior(const std::vector<ColourHit>& hits, int w, int h, int x, int y, int radius) {
  if (x < radius || y < radius || x >= w - radius || y >= h - radius) return false;
  const ColourHit& centre = hits[static_cast<std::size_t>(y) * w + x];
  if (centre.id == 0) return false;
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      const ColourHit& n = hits[static_cast<std::size_t>(y + dy) * w + x + dx];
      if (n.id != centre.id || !n.seenByDepth) return false;
    }
  }
  return true;
}

std::vector<ColourHit> castColourImage(const Scene& scene, const CameraIntrinsics& colour,
                                       const CameraIntrinsics& depthK, const RigidTransform& t) {
  std::vector<ColourHit> hits(static_cast<std::size_t>(colour.width) * colour.height);
  for (int y = 0; y < colour.height; ++y) {
    for (int x = 0; x < colour.width; ++x) {
      hits[static_cast<std::size_t>(y) * colour.width + x] =
          castColour(scene, colour, depthK, t, x, y);
    }
  }
  return hits;
}

TEST(DepthMappingSynthetic, SplattedDepthMatchesRayCastFromColourCamera) {
  const CameraIntrinsics dk = depthCamera(), ck = colourCamera();
  const RigidTransform t = smallBaseline();
  const Scene scene = tiltedPlaneAndBox();
  const cv::Mat depth = renderDepth(scene, dk);
  const MappedDepth mapped = mapDepthToColor(depth, dk, ck, t);
  ASSERT_EQ(mapped.depth.size(), cv::Size(ck.width, ck.height));
  ASSERT_EQ(mapped.depth.type(), CV_32FC1);
  ASSERT_EQ(mapped.label.type(), CV_8UC1);
  const std::vector<ColourHit> hits = castColourImage(scene, ck, dk, t);

  int compared = 0, missing = 0;
  double worst = 0.0;
  for (int y = 0; y < ck.height; ++y) {
    for (int x = 0; x < ck.width; ++x) {
      const float z = mapped.depth.at<float>(y, x);
      EXPECT_EQ(z > 0.0f, mapped.label.at<unsigned char>(y, x) == kDepthMeasured);
      if (!interior(hits, ck.width, ck.height, x, y, 2)) continue;
      if (z <= 0.0f) {
        ++missing;
        continue;
      }
      ++compared;
      worst = std::max(worst, std::abs(z - hits[static_cast<std::size_t>(y) * ck.width + x].z));
    }
  }
  record("max_depth_error_m", worst);
  EXPECT_GT(compared, 200000);
  EXPECT_EQ(missing, 0) << "interior colour pixels without depth (cracks)";
  EXPECT_LT(worst, 1e-3) << "metres";  // docs/design.md section 3: depth error < 1 mm
}

TEST(DepthMappingSynthetic, NearestPixelDepthLiesWithinPixelFootprint) {
  // Without splatting each colour pixel takes the nearest sample that rounds to it: its depth is
  // the analytic depth at a point within half a pixel of the centre (reprojection error < 0.5 px).
  const CameraIntrinsics dk = depthCamera(), ck = colourCamera();
  const RigidTransform t = smallBaseline();
  const Scene scene = tiltedPlaneAndBox();
  DepthMappingOptions options;
  options.splat = false;
  const MappedDepth mapped = mapDepthToColor(renderDepth(scene, dk), dk, ck, t, options);
  const std::vector<ColourHit> hits = castColourImage(scene, ck, dk, t);
  int compared = 0, outside = 0;
  for (int y = 0; y < ck.height; ++y) {
    for (int x = 0; x < ck.width; ++x) {
      const float z = mapped.depth.at<float>(y, x);
      if (z <= 0.0f || !interior(hits, ck.width, ck.height, x, y, 2)) continue;
      double lo = kInf, hi = -kInf;
      for (const double dy : {-0.5, 0.0, 0.5}) {
        for (const double dx : {-0.5, 0.0, 0.5}) {
          const double zc = castColour(scene, ck, dk, t, x + dx, y + dy).z;
          lo = std::min(lo, zc);
          hi = std::max(hi, zc);
        }
      }
      ++compared;
      if (z < lo - 1e-3 || z > hi + 1e-3) ++outside;
    }
  }
  EXPECT_GT(compared, 150000);
  EXPECT_EQ(outside, 0);
}

TEST(DepthMappingSynthetic, SparseSamplesLandOnTheirAnalyticProjection) {
  // Every ninth pixel only, no splatting: each sample is expected in the colour pixel that
  // contains its analytic projection, with its analytic colour-frame depth; where two samples
  // share a pixel (parallax) the nearer one.
  const CameraIntrinsics dk = depthCamera(), ck = colourCamera();
  const RigidTransform t = smallBaseline();
  const Scene scene = tiltedPlaneAndBox();
  const cv::Mat full = renderDepth(scene, dk);
  cv::Mat sparse(full.size(), CV_32FC1, cv::Scalar(0));
  std::map<std::pair<int, int>, double> expected;  // colour pixel -> nearest z
  double worstOffset = 0.0;
  for (int v = 4; v < dk.height; v += 9) {
    for (int u = 4; u < dk.width; u += 9) {
      const float z = full.at<float>(v, u);
      if (z <= 0.0f) continue;
      sparse.at<float>(v, u) = z;
      const Eigen::Vector3d p = t * dk.backproject(u, v, z);
      const Eigen::Vector2d uv = ck.project(p);
      const int x = static_cast<int>(std::lround(uv.x())),
                y = static_cast<int>(std::lround(uv.y()));
      if (x < 0 || y < 0 || x >= ck.width || y >= ck.height) continue;
      worstOffset = std::max({worstOffset, std::abs(uv.x() - x), std::abs(uv.y() - y)});
      auto [it, inserted] = expected.emplace(std::make_pair(x, y), p.z());
      if (!inserted) it->second = std::min(it->second, p.z());
    }
  }
  ASSERT_GT(expected.size(), 2000u);
  ASSERT_LE(worstOffset, 0.5);
  DepthMappingOptions options;
  options.splat = false;
  const MappedDepth mapped = mapDepthToColor(sparse, dk, ck, t, options);
  EXPECT_EQ(cv::countNonZero(mapped.depth > 0.0f), static_cast<int>(expected.size()));
  for (const auto& [pixel, z] : expected) {
    ASSERT_EQ(mapped.label.at<unsigned char>(pixel.second, pixel.first), kDepthMeasured)
        << pixel.first << "," << pixel.second;
    EXPECT_NEAR(mapped.depth.at<float>(pixel.second, pixel.first), z, 1e-5)
        << pixel.first << "," << pixel.second;  // metres (float storage)
  }
}

TEST(DepthMappingSynthetic, DenseNearestPixelDepthEqualsPerPixelReference) {
  // Every depth pixel, no splatting, both cameras distorted, a 4 cm baseline, scattered invalid
  // pixels, and image widths that are not multiples of 4 (the vectorised loops' tails). The
  // reference projects each valid pixel with the documented model (CameraIntrinsics::backproject,
  // the rigid transform, CameraIntrinsics::project), rounds to the nearest colour pixel and keeps
  // the nearest depth per pixel (z-buffer). Pixels a sample reaches within 1e-3 px of a rounding
  // boundary are skipped (float against double coordinates may round either way there).
  CameraIntrinsics dk = depthCamera(), ck = colourCamera();
  dk.width = 637, dk.height = 479;
  ck.width = 603, ck.height = 451;
  const RigidTransform t = smallBaseline();
  cv::Mat depth = renderDepth(tiltedPlaneAndBox(), dk);
  for (int v = 0; v < dk.height; ++v) {
    for (int u = 0; u < dk.width; ++u) {
      if ((u * 7 + v * 13) % 23 == 0) depth.at<float>(v, u) = 0.0f;  // holes
    }
  }
  depth.at<float>(100, 101) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(200, 202) = std::numeric_limits<float>::infinity();
  cv::Mat expected(ck.height, ck.width, CV_64FC1, cv::Scalar(kInf));
  cv::Mat ambiguous(ck.height, ck.width, CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < dk.height; ++v) {
    for (int u = 0; u < dk.width; ++u) {
      const float z = depth.at<float>(v, u);
      if (!(z > 0.0f) || !std::isfinite(z)) continue;
      const Eigen::Vector3d p = t * dk.backproject(u, v, z);
      if (p.z() <= 0.0) continue;
      const Eigen::Vector2d uv = ck.project(p);
      const double fu = uv.x() + 0.5 - std::floor(uv.x() + 0.5);
      const double fv = uv.y() + 0.5 - std::floor(uv.y() + 0.5);
      const bool nearBoundary = std::min({fu, 1.0 - fu, fv, 1.0 - fv}) < 1e-3;
      const int x = static_cast<int>(std::floor(uv.x() + 0.5));
      const int y = static_cast<int>(std::floor(uv.y() + 0.5));
      if (nearBoundary) {
        const cv::Rect around = cv::Rect(x - 1, y - 1, 3, 3) & cv::Rect(0, 0, ck.width, ck.height);
        ambiguous(around).setTo(1);
      }
      if (x < 0 || y < 0 || x >= ck.width || y >= ck.height) continue;
      double& e = expected.at<double>(y, x);
      e = std::min(e, p.z());
    }
  }
  DepthMappingOptions options;
  options.splat = false;
  for (const int threads : {1, 4}) {
    SCOPED_TRACE(threads);
    const int previous = cv::getNumThreads();
    cv::setNumThreads(threads);
    const MappedDepth mapped = mapDepthToColor(depth, dk, ck, t, options);
    cv::setNumThreads(previous);
    int compared = 0, mismatches = 0;
    double worst = 0.0;  // metres
    for (int y = 0; y < ck.height; ++y) {
      for (int x = 0; x < ck.width; ++x) {
        if (ambiguous.at<unsigned char>(y, x)) continue;
        const double e = expected.at<double>(y, x);
        const float got = mapped.depth.at<float>(y, x);
        const bool measured = mapped.label.at<unsigned char>(y, x) == kDepthMeasured;
        if (std::isfinite(e) != measured || std::isfinite(e) != (got > 0.0f)) {
          ++mismatches;
          continue;
        }
        if (!measured) continue;
        ++compared;
        worst = std::max(worst, std::abs(got - e));
      }
    }
    record("dense_reference_compared_px", compared);
    EXPECT_GT(compared, 150000);
    EXPECT_EQ(mismatches, 0) << "pixels mapped by one of reference and mapping only";
    EXPECT_LE(worst, 1e-4);  // metres
  }
}

TEST(DepthMappingOcclusion, NearerSampleWinsWhereBothProject) {
  // A box 1.3 m away in front of a wall at 3 m, colour camera 6 cm to the right (+x): at the
  // box's left edge the box samples shift further left than the wall samples behind them (the
  // shift is f b / z), so both land in the same colour pixels there.
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 525.0, 525.0, 319.5, 239.5);
  const RigidTransform t(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-0.06, 0.0, 0.0));
  Scene scene;
  scene.planes.push_back({Eigen::Vector3d(0, 0, 1), 3.0});
  scene.boxes.push_back({{-0.2, -0.2, 1.3}, {0.2, 0.2, 1.6}});
  cv::Mat ids;
  const cv::Mat depth = renderDepth(scene, k, &ids);

  // Analytic nearest-pixel z-buffer of each surface separately.
  cv::Mat nearBox(k.height, k.width, CV_64FC1, cv::Scalar(kInf));
  cv::Mat nearWall(k.height, k.width, CV_64FC1, cv::Scalar(kInf));
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d p = t * k.backproject(u, v, depth.at<float>(v, u));
      const Eigen::Vector2d uv = k.project(p);
      const int x = static_cast<int>(std::lround(uv.x())),
                y = static_cast<int>(std::lround(uv.y()));
      if (x < 0 || y < 0 || x >= k.width || y >= k.height) continue;
      double& slot =
          ids.at<int>(v, u) >= 100 ? nearBox.at<double>(y, x) : nearWall.at<double>(y, x);
      slot = std::min(slot, p.z());
    }
  }
  DepthMappingOptions pointsOnly;
  pointsOnly.splat = false;
  const MappedDepth points = mapDepthToColor(depth, k, k, t, pointsOnly);
  const MappedDepth splatted = mapDepthToColor(depth, k, k, t);
  int both = 0;
  for (int y = 0; y < k.height; ++y) {
    for (int x = 0; x < k.width; ++x) {
      const double box = nearBox.at<double>(y, x), wall = nearWall.at<double>(y, x);
      if (!std::isfinite(box) || !std::isfinite(wall)) continue;
      ++both;
      EXPECT_NEAR(points.depth.at<float>(y, x), box, 1e-5) << x << "," << y;
      EXPECT_LT(splatted.depth.at<float>(y, x), 1.7f) << x << "," << y;  // the box, not the wall
    }
  }
  EXPECT_GT(both, 300);
}

TEST(DepthMappingIdentity, RegisteredFrameIsReproducedExactly) {
  // 7-Scenes is treated as registered: identity extrinsics and equal intrinsics.
  auto source = openSource(test::dataPath("rgbd/7scenes-redkitchen"));
  const RgbdFrame frame = source->read(0);
  for (const bool splat : {true, false}) {
    SCOPED_TRACE(splat ? "splat" : "points");
    DepthMappingOptions options;
    options.splat = splat;
    const MappedDepth mapped =
        mapDepthToColor(frame.depth, frame.depthIntrinsics, frame.depthIntrinsics,
                        RigidTransform::identity(), options);
    cv::Mat difference;
    cv::absdiff(mapped.depth, frame.depth, difference);
    double worst;
    cv::minMaxLoc(difference, nullptr, &worst);
    EXPECT_LE(worst, 1e-6);  // metres, invalid pixels (0) included
    const cv::Mat valid = frame.depth > 0.0f;
    const cv::Mat measured = mapped.label == kDepthMeasured;
    EXPECT_EQ(cv::countNonZero(valid != measured), 0);
    EXPECT_EQ(cv::countNonZero(mapped.label == kDepthOutside), 0);
  }
}

TEST(DepthMappingIdentity, DistortedEqualCamerasReproduceDepth) {
  // The same with a distorted (NYU-like) camera on both sides: undistorting and distorting again
  // must land each sample back on its own pixel centre.
  const CameraIntrinsics k = depthCamera();
  const cv::Mat depth = renderDepth(tiltedPlaneAndBox(), k);
  for (const bool splat : {true, false}) {
    SCOPED_TRACE(splat ? "splat" : "points");
    DepthMappingOptions options;
    options.splat = splat;
    const MappedDepth mapped = mapDepthToColor(depth, k, k, RigidTransform::identity(), options);
    cv::Mat difference;
    cv::absdiff(mapped.depth, depth, difference);
    double worst;
    cv::minMaxLoc(difference, nullptr, &worst);
    EXPECT_LE(worst, 1e-6);
    EXPECT_EQ(cv::countNonZero(mapped.label != kDepthMeasured), 0);
  }
}

TEST(DepthMappingSplat, UpsamplingToAFinerColourGridLeavesNoCracks) {
  // Colour at twice the depth resolution: nearest-pixel mapping fills about a quarter of the
  // pixels; splatting the quads between samples fills every pixel of the surface.
  const CameraIntrinsics dk = CameraIntrinsics::fromFocal(320, 240, 290.0, 290.0, 159.5, 119.5);
  const CameraIntrinsics ck = dk.scaled(2.0);
  const RigidTransform t(
      Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitZ()).toRotationMatrix(),  // rotated too
      Eigen::Vector3d(-0.03, 0.0, 0.0));
  Scene scene;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, 0.1, -1.0).normalized();
  scene.planes.push_back({n, n.dot(Eigen::Vector3d(0, 0, 2.0))});
  const cv::Mat depth = renderDepth(scene, dk);
  const std::vector<ColourHit> hits = castColourImage(scene, ck, dk, t);
  DepthMappingOptions pointsOnly;
  pointsOnly.splat = false;
  const MappedDepth points = mapDepthToColor(depth, dk, ck, t, pointsOnly);
  const MappedDepth splatted = mapDepthToColor(depth, dk, ck, t);
  int interiorPixels = 0, splatHoles = 0, pointHoles = 0;
  double worst = 0.0;
  for (int y = 0; y < ck.height; ++y) {
    for (int x = 0; x < ck.width; ++x) {
      if (!interior(hits, ck.width, ck.height, x, y, 3)) continue;
      ++interiorPixels;
      const float z = splatted.depth.at<float>(y, x);
      if (z <= 0.0f) {
        ++splatHoles;
      } else {
        worst = std::max(worst, std::abs(z - hits[static_cast<std::size_t>(y) * ck.width + x].z));
      }
      if (points.depth.at<float>(y, x) <= 0.0f) ++pointHoles;
    }
  }
  record("upsampled_max_depth_error_m", worst);
  EXPECT_GT(interiorPixels, 250000);
  EXPECT_EQ(splatHoles, 0);
  EXPECT_GT(pointHoles, interiorPixels / 2);
  EXPECT_LT(worst, 1e-3);
}

TEST(DepthMappingLabels, ShadowIsRightOfObjectForColourCameraToTheRight) {
  // Geometry: colour camera b to the right (+x) of the depth camera, no rotation, equal
  // intrinsics. A point at depth z moves from depth column u to colour column u - f b / z: near
  // points move further left than far ones. At the box's left edge the box therefore slides over
  // the wall (occlusion, no gap); at its right edge the box slides away from the wall samples
  // next to it and uncovers wall the depth camera never saw: the shadow is at the RIGHT of the
  // foreground object, f b (1/z_near - 1/z_far) pixels wide, between the projections
  // u_right - f b / z_near of the box edge and u_right - f b / z_far of the wall next to it.
  const double f = 525.0, b = 0.05, zNear = 1.5, zFar = 3.0, cx = 319.5;
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, f, f, cx, 239.5);
  const RigidTransform t(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-b, 0.0, 0.0));
  Scene scene;
  scene.planes.push_back({Eigen::Vector3d(0, 0, 1), zFar});
  scene.boxes.push_back({{-0.2, -0.2, zNear}, {0.2, 0.2, 1.8}});
  const MappedDepth mapped = mapDepthToColor(renderDepth(scene, k), k, k, t);

  const double boxRight = cx + f * (0.2 - b) / zNear;  // colour column of the box's right edge
  const double wallNext = cx + f * (0.2 * zFar / zNear - b) / zFar;  // wall seen beside it
  const double boxLeft = cx + f * (-0.2 - b) / zNear;
  ASSERT_NEAR(wallNext - boxRight, f * b * (1.0 / zNear - 1.0 / zFar), 1e-9);  // 8.75 px
  int rows = 0;
  for (int y = 200; y <= 280; ++y) {  // rows through the middle of the box
    int shadowCount = 0;
    for (int x = 0; x < k.width; ++x) {
      if (mapped.label.at<unsigned char>(y, x) != kDepthShadow) continue;
      ++shadowCount;
      EXPECT_GT(x, boxRight - 1.0) << "shadow left of the box's right edge, row " << y;
      EXPECT_LT(x, wallNext + 1.0) << "shadow beyond the uncovered wall, row " << y;
    }
    // Every unmapped pixel of the gap is shadow: no hole, no measured depth inside it.
    for (int x = static_cast<int>(std::ceil(boxRight + 0.5)); x < wallNext - 0.5; ++x) {
      EXPECT_EQ(mapped.label.at<unsigned char>(y, x), kDepthShadow) << x << "," << y;
    }
    // The occluding (left) side has no unmapped pixel at all.
    for (int x = static_cast<int>(boxLeft) - 12; x < static_cast<int>(boxLeft) + 12; ++x) {
      EXPECT_EQ(mapped.label.at<unsigned char>(y, x), kDepthMeasured) << x << "," << y;
    }
    EXPECT_GE(shadowCount, 8);
    ++rows;
  }
  EXPECT_EQ(rows, 81);
}

TEST(DepthMappingLabels, SensorShadowBesideAnEdgeIsShadowNotHole) {
  // Raw depth that is invalid between a near and a far side (a structured-light sensor's own
  // shadow) is labelled shadow even with registered cameras; an invalid patch inside one surface
  // is a hole.
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 525.0, 525.0, 319.5, 239.5);
  cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(3.0f));
  depth(cv::Rect(200, 150, 200, 200)).setTo(1.5f);
  depth(cv::Rect(185, 150, 15, 200)).setTo(0.0f);  // invalid band left of the near square
  depth(cv::Rect(500, 60, 10, 10)).setTo(0.0f);    // invalid patch on the wall
  const MappedDepth mapped = mapDepthToColor(depth, k, k, RigidTransform::identity());
  EXPECT_EQ(cv::countNonZero(mapped.label(cv::Rect(185, 150, 15, 200)) != kDepthShadow), 0);
  EXPECT_EQ(cv::countNonZero(mapped.label(cv::Rect(500, 60, 10, 10)) != kDepthHole), 0);
}

TEST(DepthMappingLabels, WiderColourFieldOfViewIsOutsideAtTheBorders) {
  // Colour focal 400 px against depth 525 px: the depth image's outer pixel edges (u = -0.5 and
  // 639.5 at z = 3 m) land at colour columns cx + 400 (+-320 / 525 - b / 3); beyond them nothing
  // can be measured.
  const CameraIntrinsics dk = CameraIntrinsics::fromFocal(640, 480, 525.0, 525.0, 319.5, 239.5);
  const CameraIntrinsics ck = CameraIntrinsics::fromFocal(640, 480, 400.0, 400.0, 319.5, 239.5);
  const double b = 0.05;
  const RigidTransform t(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-b, 0.0, 0.0));
  Scene scene;
  scene.planes.push_back({Eigen::Vector3d(0, 0, 1), 3.0});
  const MappedDepth mapped = mapDepthToColor(renderDepth(scene, dk), dk, ck, t);
  const double left = 319.5 + 400.0 * (-320.0 / 525.0 - b / 3.0);
  const double right = 319.5 + 400.0 * (320.0 / 525.0 - b / 3.0);
  const double top = 239.5 - 400.0 * 240.0 / 525.0, bottom = 239.5 + 400.0 * 240.0 / 525.0;
  for (int y = 0; y < ck.height; ++y) {
    for (int x = 0; x < ck.width; ++x) {
      const unsigned char label = mapped.label.at<unsigned char>(y, x);
      const bool clearlyOutside = x < left - 1 || x > right + 1 || y < top - 1 || y > bottom + 1;
      const bool clearlyInside = x > left + 1 && x < right - 1 && y > top + 1 && y < bottom - 1;
      if (clearlyOutside) {
        EXPECT_EQ(label, kDepthOutside) << x << "," << y;
      }
      if (clearlyInside) {
        EXPECT_EQ(label, kDepthMeasured) << x << "," << y;
      }
    }
  }
  EXPECT_EQ(mapped.label.at<unsigned char>(0, 0), kDepthOutside);
  EXPECT_EQ(mapped.label.at<unsigned char>(479, 639), kDepthOutside);
}

TEST(DepthMappingThreads, ResultDoesNotDependOnThreadCount) {
  auto source = openSource(test::dataPath("rgbd/single/nyu"));
  const RgbdFrame frame = source->read(0);
  const int previous = cv::getNumThreads();
  cv::setNumThreads(1);
  const MappedDepth one = mapDepthToColor(frame.depth, frame.depthIntrinsics, frame.colorIntrinsics,
                                          frame.depthToColor);
  cv::setNumThreads(previous);
  const MappedDepth many = mapDepthToColor(frame.depth, frame.depthIntrinsics,
                                           frame.colorIntrinsics, frame.depthToColor);
  EXPECT_EQ(cv::countNonZero(one.depth != many.depth), 0);
  EXPECT_EQ(cv::countNonZero(one.label != many.label), 0);
}

// ---- The edge-alignment measure (docs/design.md section 3, "edge-alignment check") -----------

/// Depth: near on the left of column `split` (the contour is column split - 1), far on the right.
/// Colour: dark left of column `colourEdge`, bright from it on.
EdgeAlignment stepAlignment(float nearM, float farM, int split, int colourEdge) {
  cv::Mat depth(120, 160, CV_32FC1, cv::Scalar(farM));
  depth(cv::Rect(0, 0, split, 120)).setTo(nearM);
  cv::Mat rgb(120, 160, CV_8UC3, cv::Scalar(40, 40, 40));
  rgb(cv::Rect(colourEdge, 0, 160 - colourEdge, 120)).setTo(cv::Scalar(220, 220, 220));
  return measureEdgeAlignment(depth, rgb);
}

TEST(EdgeAlignmentMeasure, DistanceFromNearSideOfJumpToColourEdge) {
  // Contour column 59; Canny marks one of the columns 64 / 65 beside the step at 64.5: 5-6 px.
  const EdgeAlignment e = stepAlignment(1.0f, 2.0f, 60, 65);
  EXPECT_EQ(e.edgePixels, 120);
  EXPECT_NEAR(e.meanDistancePx, 5.5, 0.6) << "pixels";
  // Distances are clipped at 20 px.
  EXPECT_NEAR(stepAlignment(1.0f, 2.0f, 60, 120).meanDistancePx, 20.0, 1e-6);
}

TEST(EdgeAlignmentMeasure, JumpThresholdIsFiveCentimetresPlusThreePercent) {
  // At 1 m the threshold is 8 cm: a 7 cm step is no contour, a 9 cm step is.
  EXPECT_EQ(stepAlignment(1.0f, 1.07f, 60, 65).edgePixels, 0);
  EXPECT_TRUE(std::isnan(stepAlignment(1.0f, 1.07f, 60, 65).meanDistancePx));
  EXPECT_EQ(stepAlignment(1.0f, 1.09f, 60, 65).edgePixels, 120);
  // An invalid neighbour is no jump.
  EXPECT_EQ(stepAlignment(1.0f, 0.0f, 60, 65).edgePixels, 0);
}

// ---- Real NYU Depth v2 frame: edge alignment -------------------------------------------------

/// Mean distance (px) from depth edges to colour edges, and the edge count.
double meanEdgeDistance(const cv::Mat& depth, const cv::Mat& rgb, int* count = nullptr) {
  const EdgeAlignment e = measureEdgeAlignment(depth, rgb);
  if (count) *count = e.edgePixels;
  return e.meanDistancePx;
}

TEST(DepthMappingNyu, MappingAlignsDepthEdgesWithColourEdges) {
  auto source = openSource(test::dataPath("rgbd/single/nyu"));
  const RgbdFrame frame = source->read(0);
  ASSERT_EQ(frame.depth.size(), frame.color.size());  // so that "before" can overlay them

  int nBefore = 0, nAfter = 0;
  const double before =
      meanEdgeDistance(frame.depth, frame.color, &nBefore);  // raw as if registered
  const MappedDepth mapped = mapDepthToColor(frame.depth, frame.depthIntrinsics,
                                             frame.colorIntrinsics, frame.depthToColor);
  const double after = meanEdgeDistance(mapped.depth, frame.color, &nAfter);
  // The rotation convention: the stored R against its transpose.
  const Eigen::Matrix3d r = frame.depthToColor.rotation();
  const Eigen::Vector3d tr = frame.depthToColor.translation();
  auto alignment = [&](const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
    return meanEdgeDistance(
        mapDepthToColor(frame.depth, frame.depthIntrinsics, frame.colorIntrinsics,
                        RigidTransform(rotation, translation))
            .depth,
        frame.color);
  };
  const double transposed = alignment(r.transpose(), tr);
  // The translation sign: the source's (toolbox-derived) sign must beat its negation.
  const double negated = alignment(r, -tr);
  const double transposedNegated = alignment(r.transpose(), -tr);
  record("edge_distance_raw_as_registered_px", before);
  record("edge_distance_mapped_R_t_px", after);
  record("edge_distance_mapped_RT_t_px", transposed);
  record("edge_distance_mapped_R_minus_t_px", negated);
  record("edge_distance_mapped_RT_minus_t_px", transposedNegated);
  RecordProperty("edge_pixels_raw", nBefore);
  RecordProperty("edge_pixels_mapped", nAfter);
  EXPECT_GT(nBefore, 1000);
  EXPECT_GT(nAfter, 1000);
  EXPECT_LT(after, before);
  EXPECT_LT(after, transposed) << "R^T aligns better than the stored R";
  EXPECT_LT(negated, transposedNegated) << "R^T aligns better than the stored R";
  EXPECT_LT(after, negated) << "the negated translation aligns better than the stored one";
}

// ---- Common field of view ---------------------------------------------------------------------

double fovCoverage(const cv::Mat& label, const cv::Rect& r) {
  return cv::countNonZero(label(r) != kDepthOutside) / static_cast<double>(r.area());
}

cv::Rect centred(int w, int h, int mx, int my) { return {mx, my, w - 2 * mx, h - 2 * my}; }

TEST(DepthMappingFieldOfView, NyuCropIsCentredInsideAndCovered) {
  auto source = openSource(test::dataPath("rgbd/single/nyu"));
  const RgbdFrame frame = source->read(0);
  const MappedDepth mapped = mapDepthToColor(frame.depth, frame.depthIntrinsics,
                                             frame.colorIntrinsics, frame.depthToColor);
  ASSERT_GT(cv::countNonZero(mapped.label == kDepthOutside), 1000);  // NYU has unknown borders
  const double minCoverage = 0.98;
  const cv::Rect r = commonFieldOfView(mapped.label, minCoverage);
  const int w = mapped.label.cols, h = mapped.label.rows;
  EXPECT_GE(r.x, 0);
  EXPECT_GE(r.y, 0);
  EXPECT_EQ(r.x, w - r.x - r.width) << "left and right margins differ";
  EXPECT_EQ(r.y, h - r.y - r.height) << "top and bottom margins differ";
  EXPECT_GE(fovCoverage(mapped.label, r), minCoverage);
  // Largest: both next larger centred rectangles fall short of the coverage.
  if (r.x > 0) {
    EXPECT_LT(fovCoverage(mapped.label, centred(w, h, r.x - 1, r.y)), minCoverage);
  }
  if (r.y > 0) {
    EXPECT_LT(fovCoverage(mapped.label, centred(w, h, r.x, r.y - 1)), minCoverage);
  }
  EXPECT_LT(r.area(), w * h);
  EXPECT_GT(r.area(), w * h / 2);
  RecordProperty("nyu_common_fov", std::to_string(r.x) + " " + std::to_string(r.y) + " " +
                                       std::to_string(r.width) + " " + std::to_string(r.height));
}

TEST(DepthMappingFieldOfView, MarginsAreIndependentPerAxis) {
  cv::Mat label(480, 640, CV_8UC1, cv::Scalar(kDepthMeasured));
  label(cv::Rect(0, 0, 20, 480)).setTo(kDepthOutside);  // 20 px outside at the left only
  label(cv::Rect(0, 0, 640, 10)).setTo(kDepthOutside);  // 10 px at the top only
  label(cv::Rect(300, 200, 30, 30)).setTo(kDepthHole);  // holes are inside the field of view
  EXPECT_EQ(commonFieldOfView(label, 1.0), cv::Rect(20, 10, 600, 460));
  const cv::Rect loose = commonFieldOfView(label, 0.9);
  EXPECT_GE(fovCoverage(label, loose), 0.9);
  EXPECT_GT(loose.area(), 600 * 460);
  EXPECT_EQ(commonFieldOfView(cv::Mat(32, 32, CV_8UC1, cv::Scalar(kDepthHole)), 1.0),
            cv::Rect(0, 0, 32, 32));
}

TEST(DepthMappingFieldOfView, ThrowsWithoutAQualifyingRectangle) {
  EXPECT_THROW(commonFieldOfView(cv::Mat(480, 640, CV_8UC1, cv::Scalar(kDepthOutside))),
               InputError);
  cv::Mat label(480, 640, CV_8UC1, cv::Scalar(kDepthOutside));
  label(cv::Rect(313, 233, 15, 15)).setTo(kDepthMeasured);  // 15 x 15 in view: below 16 x 16
  EXPECT_THROW(commonFieldOfView(label, 1.0), InputError);
  EXPECT_THROW(commonFieldOfView(cv::Mat(8, 8, CV_8UC1, cv::Scalar(kDepthMeasured))), InputError);
  // Not a DepthLabel image: a wrong in-memory argument.
  EXPECT_THROW(commonFieldOfView(cv::Mat()), PreconditionError);
  EXPECT_THROW(commonFieldOfView(cv::Mat(480, 640, CV_32FC1, cv::Scalar(0))), PreconditionError);
  EXPECT_THROW(commonFieldOfView(label, 1.5), PreconditionError);
  EXPECT_THROW(commonFieldOfView(label, std::nan("")), PreconditionError);
}

// ---- Bad input ----------------------------------------------------------------------------------

/// The message of the PreconditionError `f` throws (a wrong in-memory image, core/error.hpp).
std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const PreconditionError& e) {
    return e.what();
  }
  return "(no PreconditionError)";
}

TEST(DepthMappingBadInput, WrongTypeOrSizeNamesExpectedAndGot) {
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(640, 480, 525, 525, 319.5, 239.5);
  const std::string type =
      messageOf([&] { mapDepthToColor(cv::Mat(480, 640, CV_16UC1, cv::Scalar(1000)), k, k, {}); });
  EXPECT_NE(type.find("CV_32FC1"), std::string::npos) << type;
  EXPECT_NE(type.find("CV_16UC1"), std::string::npos) << type;
  const std::string size =
      messageOf([&] { mapDepthToColor(cv::Mat(240, 320, CV_32FC1, cv::Scalar(1)), k, k, {}); });
  EXPECT_NE(size.find("320 x 240"), std::string::npos) << size;
  EXPECT_NE(size.find("640 x 480"), std::string::npos) << size;
  EXPECT_THROW(mapDepthToColor(cv::Mat(), k, k, {}), PreconditionError);
  EXPECT_THROW(mapDepthToColor(cv::Mat(480, 640, CV_32FC3, cv::Scalar(1, 1, 1)), k, k, {}),
               PreconditionError);
}

TEST(DepthMappingBadInput, InvalidIntrinsicsOrOptions) {
  const CameraIntrinsics good = CameraIntrinsics::fromFocal(64, 48, 50, 50, 31.5, 23.5);
  const cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(2.0f));
  CameraIntrinsics nanFocal = good;
  nanFocal.fx = std::nan("");
  CameraIntrinsics zeroFocal = good;
  zeroFocal.fy = 0.0;
  CameraIntrinsics nanDistortion = good;
  nanDistortion.distortion[1] = std::nan("");
  EXPECT_THROW(mapDepthToColor(depth, nanFocal, good, {}), InputError);
  EXPECT_THROW(mapDepthToColor(depth, good, nanFocal, {}), InputError);
  EXPECT_THROW(mapDepthToColor(depth, zeroFocal, good, {}), InputError);
  EXPECT_THROW(mapDepthToColor(depth, good, zeroFocal, {}), InputError);
  EXPECT_THROW(mapDepthToColor(depth, good, nanDistortion, {}), InputError);
  const RigidTransform nanPose(Eigen::Matrix3d::Identity(),
                               Eigen::Vector3d(std::nan(""), 0.0, 0.0));
  EXPECT_THROW(mapDepthToColor(depth, good, good, nanPose), InputError);
  DepthMappingOptions negative;
  negative.shadowJumpBase = -0.01f;
  EXPECT_THROW(mapDepthToColor(depth, good, good, {}, negative), PreconditionError);
  negative = {};
  negative.shadowJumpPerMetre = std::nanf("");
  EXPECT_THROW(negative.validate(), PreconditionError);
  EXPECT_NO_THROW(DepthMappingOptions{}.validate());
}

TEST(DepthMappingBadInput, AllInvalidDepthGivesOnlyOutsideAndHoles) {
  const CameraIntrinsics dk = depthCamera(), ck = colourCamera();
  const cv::Mat depth(480, 640, CV_32FC1, cv::Scalar(0));
  for (const bool splat : {true, false}) {
    DepthMappingOptions options;
    options.splat = splat;
    const MappedDepth mapped = mapDepthToColor(depth, dk, ck, smallBaseline(), options);
    EXPECT_EQ(cv::countNonZero(mapped.depth), 0);
    const cv::Mat allowed = (mapped.label == kDepthOutside) | (mapped.label == kDepthHole);
    EXPECT_EQ(cv::countNonZero(allowed), 640 * 480);
    EXPECT_GT(cv::countNonZero(mapped.label == kDepthHole), 640 * 480 / 2);
  }
  // No depth camera field of view at all in the colour image (looking the other way).
  const RigidTransform away(Eigen::AngleAxisd(CV_PI, Eigen::Vector3d::UnitY()).toRotationMatrix(),
                            Eigen::Vector3d::Zero());
  const MappedDepth none = mapDepthToColor(depth, dk, ck, away);
  EXPECT_EQ(cv::countNonZero(none.label != kDepthOutside), 0);
  EXPECT_THROW(commonFieldOfView(none.label), InputError);
}

}  // namespace
}  // namespace geomr
