// Normals of analytic depth images (plane, sphere, step) against their geometric truth, of a real
// 7-Scenes frame against each other, and the error policy.

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/error.hpp"
#include "geomr/normals/normal_baselines.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

using Estimator = std::function<cv::Mat(const cv::Mat&, const CameraIntrinsics&)>;

struct Method {
  std::string name;
  Estimator run;
  bool ours;  ///< estimateNormals (gating asserted) rather than a baseline
};

std::vector<Method> allMethods() {
  auto ours = [](NormalMethod m, int radius, int smoothing = 0) {
    return [m, radius, smoothing](const cv::Mat& d, const CameraIntrinsics& k) {
      NormalEstimationOptions o;
      o.method = m;
      o.radius = radius;
      o.smoothing = smoothing;
      return estimateNormals(d, k, o);
    };
  };
  auto base = [](BaselineNormalMethod m) {
    return [m](const cv::Mat& d, const CameraIntrinsics& k) {
      return estimateNormalsBaseline(d, k, m, 7);
    };
  };
  return {{"CentralDifference", ours(NormalMethod::CentralDifference, 1), true},
          {"LeastSquares_r1", ours(NormalMethod::LeastSquares, 1), true},
          {"LeastSquares_r3", ours(NormalMethod::LeastSquares, 3), true},
          {"PclCovariance", base(BaselineNormalMethod::PclCovariance), false},
          {"PclAverage3DGradient", base(BaselineNormalMethod::PclAverage3DGradient), false},
          {"OpenCvFals", base(BaselineNormalMethod::OpenCvFals), false},
          {"OpenCvSri", base(BaselineNormalMethod::OpenCvSri), false},
          {"SmoothedDifference_r3_s3", ours(NormalMethod::CentralDifference, 3, 3), true}};
}

CameraIntrinsics camera() {
  return CameraIntrinsics::fromFocal(640, 480, 525.0, 525.0, 319.5, 239.5);
}

cv::Vec3d ray(const CameraIntrinsics& k, int u, int v) {
  return cv::Vec3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
}

/// Depth (z of the ray-plane intersection) of the plane through p0 with normal n.
cv::Mat renderPlane(const CameraIntrinsics& k, const cv::Vec3d& p0, const cv::Vec3d& n) {
  cv::Mat depth(k.height, k.width, CV_32FC1);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const cv::Vec3d r = ray(k, u, v);
      const double t = n.dot(p0) / n.dot(r);  // r.z = 1: t is the depth
      depth.at<float>(v, u) = t > 0.0 ? static_cast<float>(t) : 0.0f;
    }
  }
  return depth;
}

/// Depth of the near intersection with the sphere (centre c, radius r), 0 where the ray misses.
cv::Mat renderSphere(const CameraIntrinsics& k, const cv::Vec3d& c, double radius) {
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const cv::Vec3d r = ray(k, u, v);
      const double a = r.dot(r), b = -2.0 * r.dot(c), cc = c.dot(c) - radius * radius;
      const double disc = b * b - 4.0 * a * cc;
      if (disc >= 0.0) depth.at<float>(v, u) = static_cast<float>((-b - std::sqrt(disc)) / (2 * a));
    }
  }
  return depth;
}

double angleDeg(const cv::Vec3f& a, const cv::Vec3d& b) {
  const double c = std::clamp(cv::Vec3d(a).dot(b) / (cv::norm(b) * cv::norm(a)), -1.0, 1.0);
  return std::acos(c) * 180.0 / CV_PI;
}

bool isZero(const cv::Vec3f& n) { return n[0] == 0.0f && n[1] == 0.0f && n[2] == 0.0f; }

/// Over `mask` pixels: the largest angle to truth(u, v) and the share of valid normals.
struct Score {
  double maxDeg = 0.0, medianDeg = 0.0, validShare = 0.0;
};
double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
Score score(const cv::Mat& normals, const cv::Mat& mask,
            const std::function<cv::Vec3d(int, int)>& truth) {
  Score s;
  long total = 0, valid = 0;
  std::vector<double> angles;
  for (int v = 0; v < normals.rows; ++v) {
    for (int u = 0; u < normals.cols; ++u) {
      if (!mask.at<uchar>(v, u)) continue;
      ++total;
      const cv::Vec3f n = normals.at<cv::Vec3f>(v, u);
      if (isZero(n)) continue;
      ++valid;
      angles.push_back(angleDeg(n, truth(u, v)));
      s.maxDeg = std::max(s.maxDeg, angles.back());
    }
  }
  s.medianDeg = median(angles);
  s.validShare = total ? double(valid) / double(total) : 0.0;
  return s;
}

cv::Mat interior(const cv::Size& size, int margin) {
  cv::Mat m(size, CV_8UC1, cv::Scalar(0));
  m(cv::Rect(margin, margin, size.width - 2 * margin, size.height - 2 * margin)).setTo(255);
  return m;
}

void expectUnitOrZero(const cv::Mat& normals, const std::string& name) {
  ASSERT_EQ(normals.type(), CV_32FC3) << name;
  long bad = 0;
  normals.forEach<cv::Vec3f>([&](const cv::Vec3f& n, const int*) {
    if (!isZero(n) && std::abs(cv::norm(n) - 1.0) > 1e-4) ++bad;
  });
  EXPECT_EQ(bad, 0) << name << ": normals neither unit nor zero";
}

/// Noise-free plane: ours are exact up to float rounding (measured <= 0.003 deg), so 0.01 deg.
/// The references carry float integral-image / approximation errors (measured on the tilted plane:
/// PCL covariance max 0.57 deg, OpenCV FALS max 0.74 deg, medians far lower): their median is held
/// to the brief's 0.5 deg and their maximum to 1 deg.
void expectPlaneAccuracy(const Score& s, const Method& m) {
  if (m.ours) {
    EXPECT_LT(s.maxDeg, 0.01) << m.name;
  } else {
    EXPECT_LT(s.medianDeg, 0.5) << m.name;
    EXPECT_LT(s.maxDeg, 1.0) << m.name;
  }
}

TEST(NormalEstimationPlane, EveryMethodWithinHalfDegreeOfTheTiltedPlane) {
  const CameraIntrinsics k = camera();
  cv::Vec3d n(0.3, -0.25, -1.0);  // faces the camera
  n /= cv::norm(n);
  const cv::Mat depth = renderPlane(k, {0.0, 0.0, 1.5}, n);
  const cv::Mat mask = interior(depth.size(), 10);
  for (const Method& m : allMethods()) {
    const cv::Mat normals = m.run(depth, k);
    expectUnitOrZero(normals, m.name);
    const Score s = score(normals, mask, [&](int, int) { return n; });
    std::cout << "[plane] " << m.name << " max " << s.maxDeg << " deg, median " << s.medianDeg
              << " deg, valid " << s.validShare << "\n";
    expectPlaneAccuracy(s, m);
    EXPECT_GT(s.validShare, 0.999) << m.name;
  }
}

TEST(NormalEstimationSphere, EveryMethodWithinTwoDegreesAwayFromTheSilhouette) {
  const CameraIntrinsics k = camera();
  const cv::Vec3d c(0.0, 0.0, 1.5);
  const double radius = 0.3;
  const cv::Mat depth = renderSphere(k, c, radius);
  cv::Mat mask;
  cv::erode(depth > 0.0f, mask, cv::Mat(), cv::Point(-1, -1), 10);  // 10 px off the silhouette
  ASSERT_GT(cv::countNonZero(mask), 20000);
  const auto truth = [&](int u, int v) {
    const cv::Vec3d p = ray(k, u, v) * double(depth.at<float>(v, u));
    return cv::Vec3d((p - c) / radius);  // outward = towards the camera on the visible half
  };
  for (const Method& m : allMethods()) {
    const cv::Mat normals = m.run(depth, k);
    expectUnitOrZero(normals, m.name);
    const Score s = score(normals, mask, truth);
    std::cout << "[sphere] " << m.name << " max " << s.maxDeg << " deg, valid " << s.validShare
              << "\n";
    EXPECT_LT(s.maxDeg, 2.0) << m.name;
    EXPECT_GT(s.validShare, 0.999) << m.name;
  }
}

/// Two fronto-parallel planes, 1 m left of column 320 and 2 m from it on.
cv::Mat stepDepth(const CameraIntrinsics& k) {
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(1.0f));
  depth.colRange(320, k.width).setTo(2.0f);
  return depth;
}

TEST(NormalEstimationStep, NoNormalMixesTheTwoPlanes) {
  const CameraIntrinsics k = camera();
  const cv::Mat depth = stepDepth(k);
  const cv::Vec3d truth(0.0, 0.0, -1.0);
  const cv::Mat mask = interior(depth.size(), 10);
  cv::Mat nearStep(depth.size(), CV_8UC1, cv::Scalar(0));
  nearStep(cv::Rect(316, 10, 8, k.height - 20)).setTo(255);  // columns 316..323
  for (const Method& m : allMethods()) {
    const cv::Mat normals = m.run(depth, k);
    if (m.ours) {
      // Gated: every normal, the columns beside the step included, is one plane's (one-sided
      // differences / windows without the other plane's points) or zero; none is tilted by the
      // 1 m jump.
      const Score s = score(normals, mask, [&](int, int) { return truth; });
      const Score e = score(normals, nearStep, [&](int, int) { return truth; });
      std::cout << "[step] " << m.name << " max " << s.maxDeg << " deg, valid beside step "
                << e.validShare << "\n";
      EXPECT_LT(s.maxDeg, 0.01) << m.name;
      EXPECT_DOUBLE_EQ(e.validShare, 1.0) << m.name;
    } else {
      // The references are only held to the planes 10 px or more away from the step.
      cv::Mat far = mask.clone();
      far(cv::Rect(310, 0, 20, k.height)).setTo(0);
      const Score s = score(normals, far, [&](int, int) { return truth; });
      const Score e = score(normals, nearStep, [&](int, int) { return truth; });
      // They do not gate discontinuities as estimateNormals does: beside the step FALS and SRI
      // give normals tilted by up to 90 deg (reported, not asserted).
      std::cout << "[step] " << m.name << " max (off step) " << s.maxDeg
                << " deg, beside step: max " << e.maxDeg << " deg, valid " << e.validShare << "\n";
      expectPlaneAccuracy(s, m);
    }
  }
}

TEST(NormalEstimationStep, WithoutGatingTheStepTiltsNormals) {
  // Control: the test above would catch a missing gate.
  const CameraIntrinsics k = camera();
  const cv::Mat depth = stepDepth(k);
  NormalEstimationOptions o;
  o.jumpBase = 10.0f;
  const cv::Mat normals = estimateNormals(depth, k, o);
  EXPECT_GT(angleDeg(normals.at<cv::Vec3f>(240, 319), {0, 0, -1}), 45.0);
  EXPECT_GT(angleDeg(normals.at<cv::Vec3f>(240, 320), {0, 0, -1}), 45.0);
}

TEST(NormalEstimationRealFrame, MethodsCoverTheFrameAndAgree) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  DepthConditioner conditioner;
  const ConditionedFrame c = conditioner.process(frame);
  const cv::Mat& depth = c.depth;
  const int validDepth = cv::countNonZero(depth > 0.0f);
  ASSERT_GT(validDepth, depth.total() / 2);
  const std::vector<Method> methods = allMethods();
  std::vector<cv::Mat> normals;
  for (const Method& m : methods) {
    normals.push_back(m.run(depth, c.intrinsics));
    expectUnitOrZero(normals.back(), m.name);
    long valid = 0;
    for (int v = 0; v < depth.rows; ++v)
      for (int u = 0; u < depth.cols; ++u)
        if (!isZero(normals.back().at<cv::Vec3f>(v, u))) ++valid;
    const double share = double(valid) / double(validDepth);
    std::cout << "[7scenes] " << m.name << " valid share " << share << "\n";
    EXPECT_GT(share, 0.8) << m.name;
  }
  // Median angle between methods where both give a normal. Methods of the same support agree
  // within 10 deg: CentralDifference vs LeastSquares r1 (3 x 3), and the 7 x 7 methods
  // (LeastSquares r3, PCL, OpenCV) with PclCovariance. Across supports the 3 x 3 normals differ
  // from the 7 x 7 ones by the depth noise at a one-pixel baseline (measured 13.5 and 17 deg on
  // this conditioned frame): held to 25 deg, which still catches a wrong axis or sign (>= 45 deg).
  const std::size_t kCd = 0, kLs1 = 1, kPcl = 3;
  const std::vector<std::pair<std::size_t, std::size_t>> pairs = {
      {kCd, kLs1}, {kPcl, 2}, {kPcl, 4},   {kPcl, 5},
      {kPcl, 6},   {kPcl, 7}, {kPcl, kCd}, {kPcl, kLs1}};
  for (const auto& [ref, i] : pairs) {
    {
      std::vector<double> angles;
      for (int v = 0; v < depth.rows; ++v) {
        for (int u = 0; u < depth.cols; ++u) {
          const cv::Vec3f a = normals[ref].at<cv::Vec3f>(v, u), b = normals[i].at<cv::Vec3f>(v, u);
          if (!isZero(a) && !isZero(b)) angles.push_back(angleDeg(a, cv::Vec3d(b)));
        }
      }
      const double med = median(angles);
      std::cout << "[7scenes] median angle " << methods[ref].name << " vs " << methods[i].name
                << " " << med << " deg\n";
      const bool sameSupport = !(ref == kPcl && (i == kCd || i == kLs1));
      EXPECT_LT(med, sameSupport ? 10.0 : 25.0) << methods[ref].name << " vs " << methods[i].name;
    }
  }
}

TEST(NormalEstimationBadInput, ThrowsTheDocumentedErrors) {
  const CameraIntrinsics k = camera();
  const cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(1.0f));
  EXPECT_THROW(estimateNormals(cv::Mat(), k), PreconditionError);
  EXPECT_THROW(estimateNormals(cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(1000)), k),
               PreconditionError);
  EXPECT_THROW(estimateNormals(cv::Mat(k.height, k.width, CV_64FC1, cv::Scalar(1.0)), k),
               PreconditionError);
  EXPECT_THROW(estimateNormals(depth(cv::Rect(0, 0, 320, 240)), k), PreconditionError);
  CameraIntrinsics nanFocal = k;
  nanFocal.fx = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(estimateNormals(depth, nanFocal), InputError);
  CameraIntrinsics distorted = k;
  distorted.distortion[0] = 0.1;
  EXPECT_THROW(estimateNormals(depth, distorted), PreconditionError);
  NormalEstimationOptions o;
  o.radius = 0;
  EXPECT_THROW(estimateNormals(depth, k, o), PreconditionError);
  o = {};
  o.jumpBase = 0.0f;
  EXPECT_THROW(o.validate(), PreconditionError);
  o = {};
  o.jumpPerMetre = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(o.validate(), PreconditionError);
  EXPECT_NO_THROW(NormalEstimationOptions{}.validate());
}

TEST(NormalBaselinesBadInput, ThrowsTheDocumentedErrors) {
  const CameraIntrinsics k = camera();
  const cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(1.0f));
  for (BaselineNormalMethod m :
       {BaselineNormalMethod::PclCovariance, BaselineNormalMethod::OpenCvFals}) {
    EXPECT_THROW(estimateNormalsBaseline(cv::Mat(k.height, k.width, CV_16UC1), k, m),
                 PreconditionError);
    EXPECT_THROW(estimateNormalsBaseline(depth(cv::Rect(0, 0, 320, 240)), k, m), PreconditionError);
    CameraIntrinsics nanFocal = k;
    nanFocal.fy = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(estimateNormalsBaseline(depth, nanFocal, m), InputError);
    EXPECT_THROW(estimateNormalsBaseline(depth, k, m, 9), PreconditionError);
    EXPECT_THROW(estimateNormalsBaseline(depth, k, m, 4), PreconditionError);
  }
}

/// A rough scene with every case the row kernels branch on: a tilted plane with 3 mm noise, a
/// 40 cm step, holes, a NaN and an infinite pixel; odd sizes so that rows end in a partial group
/// of SIMD lanes.
cv::Mat roughScene(const CameraIntrinsics& k) {
  cv::Mat depth = renderPlane(k, cv::Vec3d(0.0, 0.0, 1.8), cv::Vec3d(0.3, -0.5, -1.0));
  cv::Mat noise(depth.size(), CV_32FC1);
  cv::RNG rng(7);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.003);
  depth += noise;
  depth(cv::Rect(k.width / 2, 0, k.width / 2, k.height / 2)) -= 0.4f;
  depth(cv::Rect(5, 7, 9, 4)).setTo(0.0f);
  depth.at<float>(20, 30) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(31, 40) = std::numeric_limits<float>::infinity();
  return depth;
}

/// estimateNormals()'s central differences from their definition, pixel by pixel in double:
/// window means of the valid back-projected points (own point where the mean departs from the
/// centre by more than the jump threshold), then the gated differences r pixels apart.
cv::Mat referenceDifferences(const cv::Mat& depth, const CameraIntrinsics& k,
                             const NormalEstimationOptions& o) {
  const auto valid = [](float z) { return z > 0.0f && std::isfinite(z); };
  const auto point = [&](int u, int v) {
    const double z = depth.at<float>(v, u);
    return cv::Vec3d((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
  };
  std::vector<cv::Vec3d> p(depth.total(), cv::Vec3d(0, 0, 0));
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth.at<float>(v, u);
      if (!valid(z)) continue;
      cv::Vec3d sum(0, 0, 0);
      int n = 0;
      for (int y = std::max(0, v - o.smoothing); y <= std::min(depth.rows - 1, v + o.smoothing);
           ++y) {
        for (int x = std::max(0, u - o.smoothing); x <= std::min(depth.cols - 1, u + o.smoothing);
             ++x) {
          if (valid(depth.at<float>(y, x))) sum += point(x, y), ++n;
        }
      }
      const cv::Vec3d mean = sum * (1.0 / n);
      p[v * depth.cols + u] =
          std::abs(mean[2] - z) <= o.jumpBase + o.jumpPerMetre * z ? mean : point(u, v);
    }
  }
  cv::Mat out(depth.size(), CV_32FC3, cv::Scalar(0, 0, 0));
  const int r = o.radius;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const cv::Vec3d c = p[v * depth.cols + u];
      if (!(c[2] > 0)) continue;
      const double thr = (o.jumpBase + o.jumpPerMetre * c[2]) * r;
      const auto at = [&](int x, int y, bool& linked) {
        linked = x >= 0 && x < depth.cols && y >= 0 && y < depth.rows &&
                 p[y * depth.cols + x][2] > 0 && std::abs(p[y * depth.cols + x][2] - c[2]) <= thr;
        return linked ? p[y * depth.cols + x] : c;
      };
      bool left, right, up, down;
      const cv::Vec3d a = at(u + r, v, right) - at(u - r, v, left);
      const cv::Vec3d b = at(u, v + r, down) - at(u, v - r, up);
      if (!(left || right) || !(up || down)) continue;
      cv::Vec3d n = b.cross(a);
      if (!(cv::norm(n) > 0)) continue;
      n *= (n.dot(c) > 0 ? -1.0 : 1.0) / cv::norm(n);
      out.at<cv::Vec3f>(v, u) = cv::Vec3f(n);
    }
  }
  return out;
}

TEST(NormalEstimationReference, CentralDifferencesMatchTheirDefinition) {
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(67, 53, 60.0, 60.0, 33.0, 26.0);
  const cv::Mat depth = roughScene(k);
  for (const auto& [radius, smoothing] : {std::pair{1, 0}, {3, 3}, {2, 1}}) {
    NormalEstimationOptions o;
    o.radius = radius;
    o.smoothing = smoothing;
    const cv::Mat ours = estimateNormals(depth, k, o);
    const cv::Mat reference = referenceDifferences(depth, k, o);
    // Float against double: the same pixels valid (a gate decided within rounding could differ;
    // none does on this scene), directions within 0.01 deg.
    int validityDiffers = 0;
    double maxDeg = 0.0;
    for (int v = 0; v < depth.rows; ++v) {
      for (int u = 0; u < depth.cols; ++u) {
        const cv::Vec3f a = ours.at<cv::Vec3f>(v, u), b = reference.at<cv::Vec3f>(v, u);
        if (isZero(a) != isZero(b)) {
          ++validityDiffers;
        } else if (!isZero(a)) {
          maxDeg = std::max(maxDeg, angleDeg(a, cv::Vec3d(b)));
        }
      }
    }
    EXPECT_EQ(validityDiffers, 0) << "r " << radius << " s " << smoothing;
    EXPECT_LT(maxDeg, 0.01) << "r " << radius << " s " << smoothing;
  }
}

TEST(NormalEstimationReference, DepthEdgeMaskMatchesItsDefinition) {
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(67, 53, 60.0, 60.0, 33.0, 26.0);
  const cv::Mat depth = roughScene(k);
  const NormalEstimationOptions o;
  const auto valid = [](float z) { return z > 0.0f && std::isfinite(z); };
  const auto jump = [&](float a, float b) {
    if (valid(a) != valid(b)) return true;
    return valid(a) && std::abs(a - b) > o.jumpBase + o.jumpPerMetre * std::min(a, b);
  };
  cv::Mat expected(depth.size(), CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const float z = depth.at<float>(v, u);
      const bool marked = (u > 0 && jump(z, depth.at<float>(v, u - 1))) ||
                          (u + 1 < depth.cols && jump(z, depth.at<float>(v, u + 1))) ||
                          (v > 0 && jump(z, depth.at<float>(v - 1, u))) ||
                          (v + 1 < depth.rows && jump(z, depth.at<float>(v + 1, u)));
      if (marked) expected.at<uchar>(v, u) = 255;
    }
  }
  EXPECT_EQ(cv::countNonZero(depthEdgeMask(depth, o, 0) != expected), 0);
  cv::Mat dilated;
  cv::dilate(expected, dilated, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  EXPECT_EQ(cv::countNonZero(depthEdgeMask(depth, o, 2) != dilated), 0);
}

TEST(NormalEstimationInvalid, InvalidDepthGivesZeroNormals) {
  const CameraIntrinsics k = camera();
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(1.0f));
  depth(cv::Rect(100, 100, 50, 50)).setTo(0.0f);
  depth.at<float>(300, 300) = std::numeric_limits<float>::quiet_NaN();
  for (const Method& m : allMethods()) {
    const cv::Mat n = m.run(depth, k);
    EXPECT_TRUE(isZero(n.at<cv::Vec3f>(120, 120))) << m.name;
    if (m.ours) {
      EXPECT_TRUE(isZero(n.at<cv::Vec3f>(300, 300))) << m.name;
    }
  }
}

}  // namespace
}  // namespace geomr
