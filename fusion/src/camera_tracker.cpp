#include "geomr/fusion/camera_tracker.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <utility>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>
#include <opencv2/rgbd.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"

namespace geomr {

namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr int kLevels = 3;
/// Neighbouring depths that differ by more than this share of the depth lie across an occlusion
/// edge: no normal there, and not averaged into one coarse pixel.
constexpr float kMaxRelativeDepthStep = 0.05f;
/// Gauss-Newton stops early at a level when the update moves less than this (radians, metres).
constexpr double kConvergedUpdate = 1e-7;

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// --- point maps -------------------------------------------------------------------------------

/// Vertices and unit normals of one pyramid level in one camera frame; a pixel is valid when its
/// normal is non-zero.
struct PointMap {
  CameraIntrinsics k;
  cv::Mat points;   ///< CV_32FC3, metres
  cv::Mat normals;  ///< CV_32FC3, unit, facing the camera; 0 where invalid
};
using PointPyramid = std::array<PointMap, kLevels>;

bool depthStep(float a, float b) {
  return std::abs(a - b) > kMaxRelativeDepthStep * std::min(a, b);
}

/// Vertices of `depth` (0 = invalid) through pinhole `k`, metres; 0 where invalid.
cv::Mat backproject(const cv::Mat& depth, const CameraIntrinsics& k) {
  cv::Mat points(depth.size(), CV_32FC3, cv::Scalar::all(0));
  const float fx = float(k.fx), fy = float(k.fy), cx = float(k.cx), cy = float(k.cy);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    auto* p = points.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      if (d[u] > 0.0f) p[u] = {(u - cx) / fx * d[u], (v - cy) / fy * d[u], d[u]};
    }
  }
  return points;
}

/// The point map of a depth image: its vertices, and normals by central differences of the
/// vertex map (none across occlusion edges), oriented towards the camera.
PointMap pointMapFromDepth(const cv::Mat& depth, const CameraIntrinsics& k) {
  PointMap m{k, backproject(depth, k), cv::Mat(depth.size(), CV_32FC3, cv::Scalar::all(0))};
  auto valid = [](float z, float neighbour) {
    return neighbour > 0.0f && !depthStep(z, neighbour);
  };
  tbb::parallel_for(tbb::blocked_range<int>(1, std::max(1, depth.rows - 1)),
                    [&](const tbb::blocked_range<int>& r) {
                      for (int v = r.begin(); v < r.end(); ++v) {
                        const float* d = depth.ptr<float>(v);
                        const float* up = depth.ptr<float>(v - 1);
                        const float* down = depth.ptr<float>(v + 1);
                        const auto* p = m.points.ptr<cv::Vec3f>(v);
                        const auto* pu = m.points.ptr<cv::Vec3f>(v - 1);
                        const auto* pd = m.points.ptr<cv::Vec3f>(v + 1);
                        auto* n = m.normals.ptr<cv::Vec3f>(v);
                        for (int u = 1; u < depth.cols - 1; ++u) {
                          const float z = d[u];
                          if (!(z > 0.0f) || !valid(z, d[u - 1]) || !valid(z, d[u + 1]) ||
                              !valid(z, up[u]) || !valid(z, down[u])) {
                            continue;
                          }
                          cv::Vec3f normal = (p[u + 1] - p[u - 1]).cross(pd[u] - pu[u]);
                          const float len = float(cv::norm(normal));
                          if (!(len > 0.0f)) continue;
                          normal /= len;
                          n[u] = normal.dot(p[u]) > 0.0f ? -normal : normal;
                        }
                      }
                    });
  return m;
}

/// The point map of a ray-cast model view: vertices from its depth, the TSDF-gradient normals.
PointMap pointMapFromRayCast(const RayCastResult& view, const CameraIntrinsics& k) {
  PointMap m{k, backproject(view.depth, k), view.normals.clone()};
  m.normals.setTo(cv::Scalar::all(0), view.depth <= 0.0f);
  return m;
}

/// Half resolution: each 2 x 2 block becomes the mean of its valid pixels on the nearest surface
/// (depth within kMaxRelativeDepthStep of the block's nearest), normals renormalised.
PointMap downsample(const PointMap& fine) {
  const int w = fine.points.cols / 2, h = fine.points.rows / 2;
  PointMap m{fine.k.scaled(0.5), cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0)),
             cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0))};
  m.k.width = w;
  m.k.height = h;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      float nearest = 0.0f;
      for (int dv = 0; dv < 2; ++dv) {
        for (int du = 0; du < 2; ++du) {
          const float z = fine.points.at<cv::Vec3f>(2 * v + dv, 2 * u + du)[2];
          if (fine.normals.at<cv::Vec3f>(2 * v + dv, 2 * u + du) != cv::Vec3f() &&
              (nearest == 0.0f || z < nearest)) {
            nearest = z;
          }
        }
      }
      if (nearest == 0.0f) continue;
      cv::Vec3f point(0, 0, 0), normal(0, 0, 0);
      int count = 0;
      for (int dv = 0; dv < 2; ++dv) {
        for (int du = 0; du < 2; ++du) {
          const cv::Vec3f& p = fine.points.at<cv::Vec3f>(2 * v + dv, 2 * u + du);
          const cv::Vec3f& n = fine.normals.at<cv::Vec3f>(2 * v + dv, 2 * u + du);
          if (n == cv::Vec3f() || depthStep(p[2], nearest)) continue;
          point += p;
          normal += n;
          ++count;
        }
      }
      const float len = float(cv::norm(normal));
      if (!(len > 0.0f)) continue;
      m.points.at<cv::Vec3f>(v, u) = point / float(count);
      m.normals.at<cv::Vec3f>(v, u) = normal / len;
    }
  }
  return m;
}

/// The pyramid of a point map: level l at 1 / 2^l of `fullWidth` pixels across, by downsampling;
/// a level-0 map already coarser than that (a reduced-resolution model view) serves as is until
/// the levels reach its resolution.
PointPyramid pyramidOf(PointMap level0, int fullWidth) {
  PointPyramid pyramid;
  pyramid[0] = std::move(level0);
  for (int l = 1; l < kLevels; ++l) {
    const PointMap& finer = pyramid[l - 1];
    pyramid[l] = finer.k.width > (fullWidth >> l) ? downsample(finer) : finer;
  }
  return pyramid;
}

// --- point-to-plane Gauss-Newton ----------------------------------------------------------------

/// The normal equations of one iteration, summed over correspondences.
struct NormalEquations {
  Matrix6d jtj = Matrix6d::Zero();
  Vector6d jtr = Vector6d::Zero();
  double squaredResiduals = 0.0;  ///< unweighted
  std::size_t inliers = 0;

  void add(const NormalEquations& o) {
    jtj += o.jtj;
    jtr += o.jtr;
    squaredResiduals += o.squaredResiduals;
    inliers += o.inliers;
  }
};

struct Gates {
  float maxDistance, minNormalCos, huberDelta;
  bool noiseWeighting;
};

/// Axial depth noise of a Kinect-like sensor at depth `z` metres relative to its value at 1 m:
/// sigma(z) = 1.2 mm + 1.9 mm (z - 0.4 m)^2 (Nguyen, Izadi and Lovell 2012).
inline float relativeDepthNoise(float z) {
  constexpr float kAt1m = 0.0012f + 0.0019f * 0.36f;
  return (0.0012f + 0.0019f * (z - 0.4f) * (z - 0.4f)) / kAt1m;
}

/// Projective data association of `frame` (current camera) into `model` (reference camera)
/// under `frameToModel`, and the point-to-plane terms r = m . (T p - q) with J = [T p x m, m]
/// for the left increment (exp(omega), v) applied to T (Chen and Medioni 1992; KinectFusion).
NormalEquations accumulate(const PointMap& frame, const PointMap& model,
                           const RigidTransform& frameToModel, const Gates& gates) {
  const Eigen::Matrix3f r = frameToModel.rotation().cast<float>();
  const Eigen::Vector3f t = frameToModel.translation().cast<float>();
  const float fx = float(model.k.fx), fy = float(model.k.fy), cx = float(model.k.cx),
              cy = float(model.k.cy);
  const int w = model.points.cols, h = model.points.rows;
  return tbb::parallel_reduce(
      tbb::blocked_range<int>(0, frame.points.rows), NormalEquations(),
      [&](const tbb::blocked_range<int>& rows, NormalEquations sum) {
        // One row's terms summed in float (at most a few thousand), rows summed in double; of
        // the symmetric J^T J only the upper triangle (21 entries, row by row) is summed.
        std::array<float, 21> rowJtj;
        Eigen::Matrix<float, 6, 1> rowJtr;
        for (int v = rows.begin(); v < rows.end(); ++v) {
          rowJtj.fill(0.0f);
          rowJtr.setZero();
          const auto* fp = frame.points.ptr<cv::Vec3f>(v);
          const auto* fn = frame.normals.ptr<cv::Vec3f>(v);
          for (int u = 0; u < frame.points.cols; ++u) {
            if (fn[u] == cv::Vec3f()) continue;
            const Eigen::Vector3f p = r * Eigen::Vector3f(fp[u][0], fp[u][1], fp[u][2]) + t;
            if (!(p.z() > 0.0f)) continue;
            // The nearest model pixel; comparisons written so that NaN fails them.
            const float iz = 1.0f / p.z();
            const float su = fx * p.x() * iz + cx + 0.5f, sv = fy * p.y() * iz + cy + 0.5f;
            if (!(su >= 0.0f && su < float(w) && sv >= 0.0f && sv < float(h))) continue;
            const int mu = int(su), mv = int(sv);
            const cv::Vec3f& mnv = model.normals.at<cv::Vec3f>(mv, mu);
            if (mnv == cv::Vec3f()) continue;
            const cv::Vec3f& mqv = model.points.at<cv::Vec3f>(mv, mu);
            const Eigen::Vector3f q(mqv[0], mqv[1], mqv[2]), m(mnv[0], mnv[1], mnv[2]);
            const Eigen::Vector3f d = p - q;
            if (d.squaredNorm() > gates.maxDistance * gates.maxDistance) continue;
            const Eigen::Vector3f n = r * Eigen::Vector3f(fn[u][0], fn[u][1], fn[u][2]);
            if (n.dot(m) < gates.minNormalCos) continue;
            const float residual = m.dot(d);
            // Huber on the residual in units of the depth noise at this depth, relative to 1 m.
            const float noise = gates.noiseWeighting ? relativeDepthNoise(fp[u][2]) : 1.0f;
            const float absR = std::abs(residual) / noise;
            const float huber = absR <= gates.huberDelta ? 1.0f : gates.huberDelta / absR;
            const float weight = huber / (noise * noise);
            Eigen::Matrix<float, 6, 1> j;
            j.head<3>() = p.cross(m);
            j.tail<3>() = m;
            const Eigen::Matrix<float, 6, 1> wj = weight * j;
            for (int a = 0, e = 0; a < 6; ++a) {
              for (int b = a; b < 6; ++b) rowJtj[std::size_t(e++)] += wj[a] * j[b];
            }
            rowJtr += residual * wj;
            sum.squaredResiduals += double(residual) * residual;
            ++sum.inliers;
          }
          for (int a = 0, e = 0; a < 6; ++a) {
            for (int b = a; b < 6; ++b, ++e) {
              sum.jtj(a, b) += double(rowJtj[std::size_t(e)]);
              if (b != a) sum.jtj(b, a) += double(rowJtj[std::size_t(e)]);
            }
          }
          sum.jtr += rowJtr.cast<double>();
        }
        return sum;
      },
      [](NormalEquations a, const NormalEquations& b) {
        a.add(b);
        return a;
      });
}

/// The increment solving the normal equations, applied on the left; nullopt when they are
/// singular or the solution is not finite.
std::optional<RigidTransform> solveIncrement(const NormalEquations& eq) {
  const Matrix6d& a = eq.jtj;
  const Eigen::LDLT<Matrix6d> ldlt(a);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12 * a.trace())) {
    return std::nullopt;
  }
  const Vector6d x = ldlt.solve(-eq.jtr);
  if (!x.allFinite()) return std::nullopt;
  const Eigen::Vector3d omega = x.head<3>();
  const double angle = omega.norm();
  const Eigen::Matrix3d rotation = angle > 0.0
                                       ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                                       : Eigen::Matrix3d::Identity();
  return RigidTransform(rotation, x.tail<3>());
}

struct Alignment {
  RigidTransform frameToModel;
  std::size_t inliers = 0;
  double residualRms = 0.0;
  int iterations = 0;
  bool solved = false;  ///< the finest level with iterations had a regular system
};

/// Coarse-to-fine point-to-plane alignment of `frame` to `model`, from the identity. The inliers
/// and residual are those of the last full-resolution iteration (before its small update).
Alignment align(const PointPyramid& frame, const PointPyramid& model,
                const CameraTrackerOptions& o) {
  const Gates gates{float(o.maxPointDistance), float(std::cos(o.maxNormalAngleDeg * kDegToRad)),
                    float(o.huberDelta), o.noiseWeighting};
  Alignment a;
  for (int level = kLevels - 1; level >= 0; --level) {
    const int count = o.iterations[std::size_t(level)];
    if (count == 0) continue;
    a.solved = false;
    for (int it = 0; it < count; ++it) {
      const NormalEquations eq = accumulate(frame[level], model[level], a.frameToModel, gates);
      ++a.iterations;
      a.inliers = eq.inliers;
      a.residualRms = eq.inliers ? std::sqrt(eq.squaredResiduals / double(eq.inliers)) : 0.0;
      const std::optional<RigidTransform> step =
          eq.inliers >= 6 ? solveIncrement(eq) : std::nullopt;
      if (!step) break;
      a.solved = true;
      a.frameToModel = *step * a.frameToModel;
      if (Eigen::AngleAxisd(step->rotation()).angle() + step->translation().norm() <
          kConvergedUpdate) {
        break;
      }
    }
  }
  return a;
}

// --- OpenCV baselines -------------------------------------------------------------------------

cv::Ptr<cv::rgbd::Odometry> makeOdometry(const CameraTrackerOptions& o, const CameraIntrinsics& k) {
  const cv::Mat camera(k.matrix());
  const float minDepth = float(o.minDepth), maxDepth = float(o.maxDepth);
  // OpenCV's defaults otherwise (depth difference gate 7 cm, 7 % of the points, its iterations).
  switch (o.method) {
    case TrackingMethod::CvIcp:
      return cv::rgbd::ICPOdometry::create(camera, minDepth, maxDepth);
    case TrackingMethod::CvRgbd:
      return cv::rgbd::RgbdOdometry::create(camera, minDepth, maxDepth);
    case TrackingMethod::CvRgbdIcp:
      return cv::rgbd::RgbdICPOdometry::create(camera, minDepth, maxDepth);
    case TrackingMethod::Geomr:
      break;
  }
  return {};
}

bool usesColor(TrackingMethod m) {
  return m == TrackingMethod::CvRgbd || m == TrackingMethod::CvRgbdIcp;
}

bool colorRegisteredToDepth(const RgbdFrame& f) {
  return !f.color.empty() && f.color.size() == f.depth.size() &&
         f.depthToColor.matrix().isIdentity(1e-9) && f.colorIntrinsics == f.depthIntrinsics;
}

std::string describeLength(double metres) {
  std::ostringstream s;
  s.precision(3);
  s << metres * 100.0 << " cm";
  return s.str();
}

}  // namespace

std::string_view trackingMethodName(TrackingMethod method) {
  switch (method) {
    case TrackingMethod::Geomr:
      return "geomr";
    case TrackingMethod::CvIcp:
      return "cv-icp";
    case TrackingMethod::CvRgbd:
      return "cv-rgbd";
    case TrackingMethod::CvRgbdIcp:
      return "cv-rgbd-icp";
  }
  return "";
}

std::optional<TrackingMethod> parseTrackingMethod(std::string_view name) {
  for (TrackingMethod m : {TrackingMethod::Geomr, TrackingMethod::CvIcp, TrackingMethod::CvRgbd,
                           TrackingMethod::CvRgbdIcp}) {
    if (name == trackingMethodName(m)) return m;
  }
  return std::nullopt;
}

void CameraTrackerOptions::validate() const {
  volume.validate();
  auto fail = [](const std::string& m) { throw PreconditionError("CameraTrackerOptions: " + m); };
  auto positive = [&](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0)) fail(std::string(name) + " must be finite and > 0");
  };
  if (!(std::isfinite(minDepth) && std::isfinite(maxDepth) && minDepth >= 0.0 &&
        minDepth < maxDepth)) {
    fail("depth range must be finite with 0 <= minDepth < maxDepth");
  }
  if (bilateralDiameter < 3 || bilateralDiameter > 15 || bilateralDiameter % 2 == 0) {
    fail("bilateralDiameter " + std::to_string(bilateralDiameter) + " must be odd in [3, 15]");
  }
  positive(bilateralSigmaPixels, "bilateralSigmaPixels");
  positive(bilateralSigmaDepth, "bilateralSigmaDepth");
  for (int n : iterations) {
    if (n < 0 || n > 50) fail("iterations per level must be in [0, 50]");
  }
  if (iterations[0] < 1) fail("iterations at full resolution (level 0) must be at least 1");
  if (modelWidth < 1) fail("modelWidth must be at least 1 pixel");
  positive(maxPointDistance, "maxPointDistance");
  if (!(std::isfinite(maxNormalAngleDeg) && maxNormalAngleDeg > 0.0 && maxNormalAngleDeg <= 90.0)) {
    fail("maxNormalAngleDeg must be in (0, 90]");
  }
  positive(huberDelta, "huberDelta");
  if (!(minInlierFraction >= 0.0 && minInlierFraction <= 1.0)) {
    fail("minInlierFraction must be in [0, 1]");
  }
  positive(maxResidualRms, "maxResidualRms");
  positive(maxTranslationJump, "maxTranslationJump");
  positive(maxRotationJumpDeg, "maxRotationJumpDeg");
}

struct CameraTracker::Impl {
  CameraTrackerOptions options;
  TsdfVolume volume;
  std::optional<CameraIntrinsics> firstIntrinsics;
  std::optional<RigidTransform> lastGood;  ///< pose of the last integrated frame
  // Geomr: the model view at lastGood, ray cast again only after an integration.
  std::optional<PointPyramid> model;
  // cv methods: the last good frame with its cache.
  cv::Ptr<cv::rgbd::Odometry> odometry;
  cv::Ptr<cv::rgbd::OdometryFrame> lastGoodFrame;

  explicit Impl(const CameraTrackerOptions& o) : options((o.validate(), o)), volume(o.volume) {}

  void checkFrame(const RgbdFrame& frame) const;
  cv::Mat trackingDepth(const RgbdFrame& frame, std::size_t& validPixels) const;
  /// The frame's pose relative to the last good one (nullopt: lost, reason set).
  std::optional<RigidTransform> alignGeomr(const cv::Mat& depth, const RgbdFrame& frame,
                                           TrackingResult& result);
  std::optional<RigidTransform> alignCv(const cv::Mat& depth, const RgbdFrame& frame,
                                        cv::Ptr<cv::rgbd::OdometryFrame>& current,
                                        TrackingResult& result);
  bool healthy(const RigidTransform& relative, TrackingResult& result) const;
  void integrate(const RgbdFrame& frame, const RigidTransform& pose, TrackingResult& result);
};

void CameraTracker::Impl::checkFrame(const RgbdFrame& frame) const {
  if (!frame.hasDepth()) throw FrameError(frame.index, "has no depth to track");
  if (frame.depth.type() != CV_32FC1 || frame.depth.cols != frame.depthIntrinsics.width ||
      frame.depth.rows != frame.depthIntrinsics.height) {
    throw FrameError(frame.index, "depth must be CV_32FC1 of the depth camera's size");
  }
  if (frame.depthIntrinsics.hasDistortion()) {
    throw FrameError(frame.index,
                     "depth camera has lens distortion; tracking needs a pinhole depth camera");
  }
  if (firstIntrinsics &&
      (frame.depth.cols != firstIntrinsics->width || frame.depth.rows != firstIntrinsics->height)) {
    throw FrameError(frame.index, "depth is " + std::to_string(frame.depth.cols) + " x " +
                                      std::to_string(frame.depth.rows) + ", expected " +
                                      std::to_string(firstIntrinsics->width) + " x " +
                                      std::to_string(firstIntrinsics->height) +
                                      " as the first frame's");
  }
  if (usesColor(options.method) && !colorRegisteredToDepth(frame)) {
    throw FrameError(frame.index, std::string(trackingMethodName(options.method)) +
                                      " needs colour registered to the depth (same camera)");
  }
}

cv::Mat CameraTracker::Impl::trackingDepth(const RgbdFrame& frame, std::size_t& validPixels) const {
  const float lo = float(options.minDepth), hi = float(options.maxDepth);
  cv::Mat depth(frame.depth.size(), CV_32FC1);
  validPixels = 0;
  for (int v = 0; v < depth.rows; ++v) {
    const float* in = frame.depth.ptr<float>(v);
    float* out = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const bool valid = in[u] >= lo && in[u] <= hi;  // false for NaN
      out[u] = valid ? in[u] : 0.0f;
      validPixels += valid;
    }
  }
  if (options.depthFilter == TrackingDepthFilter::None) return depth;
  // Invalid pixels (0) are metres away from any valid depth, so their range weight vanishes;
  // they stay invalid.
  cv::Mat filtered;
  cv::bilateralFilter(depth, filtered, options.bilateralDiameter, options.bilateralSigmaDepth,
                      options.bilateralSigmaPixels);
  filtered.setTo(0.0f, depth == 0.0f);
  return filtered;
}

std::optional<RigidTransform> CameraTracker::Impl::alignGeomr(const cv::Mat& depth,
                                                              const RgbdFrame& frame,
                                                              TrackingResult& result) {
  if (!model) {
    const Stopwatch rayCast;
    RayCastOptions ro;
    ro.minDepth = options.minDepth;
    ro.maxDepth = options.maxDepth + options.volume.truncation;
    ro.color = false;
    double scale = 1.0;
    while (scale > 0.25 && frame.depthIntrinsics.width * scale / 2 >= options.modelWidth) {
      scale /= 2;
    }
    const CameraIntrinsics k =
        scale == 1.0 ? frame.depthIntrinsics : frame.depthIntrinsics.scaled(scale);
    const RayCastResult view = volume.rayCast(k, *lastGood, ro);
    model = pyramidOf(pointMapFromRayCast(view, k), frame.depthIntrinsics.width);
    result.rayCastMs = rayCast.elapsedMs();
  }
  const Stopwatch track;
  const PointPyramid current =
      pyramidOf(pointMapFromDepth(depth, frame.depthIntrinsics), frame.depthIntrinsics.width);
  const Alignment a = align(current, *model, options);
  result.trackMs += track.elapsedMs();
  result.inliers = a.inliers;
  result.residualRms = a.residualRms;
  result.iterations = a.iterations;
  if (!a.solved) {
    result.lostReason = "alignment failed: singular point-to-plane system";
    return std::nullopt;
  }
  const double fraction = result.validPixels ? double(a.inliers) / double(result.validPixels) : 0.0;
  if (fraction < options.minInlierFraction) {
    std::ostringstream s;
    s.precision(3);
    s << "inliers " << fraction * 100.0 << " % of the valid depth, below "
      << options.minInlierFraction * 100.0 << " %";
    result.lostReason = s.str();
    return std::nullopt;
  }
  if (a.residualRms > options.maxResidualRms) {
    result.lostReason = "residual " + describeLength(a.residualRms) + " RMS above " +
                        describeLength(options.maxResidualRms);
    return std::nullopt;
  }
  return a.frameToModel;
}

std::optional<RigidTransform> CameraTracker::Impl::alignCv(
    const cv::Mat& depth, const RgbdFrame& frame, cv::Ptr<cv::rgbd::OdometryFrame>& current,
    TrackingResult& result) {
  const Stopwatch track;
  cv::Mat gray;
  if (usesColor(options.method)) cv::cvtColor(frame.color, gray, cv::COLOR_RGB2GRAY);
  cv::Mat rt;
  bool ok = false;
  try {
    current = cv::rgbd::OdometryFrame::create(gray, depth, depth > 0.0f);
    odometry->prepareFrameCache(current, cv::rgbd::OdometryFrame::CACHE_ALL);
    // Rt maps points of the source (this frame) into the destination (the last good frame).
    if (lastGoodFrame) ok = odometry->compute(current, lastGoodFrame, rt);
  } catch (const cv::Exception& e) {
    // OpenCV rejects what it cannot align (images too small for its pyramid, ...).
    current.release();
    result.trackMs += track.elapsedMs();
    result.lostReason =
        std::string(trackingMethodName(options.method)) + " odometry failed: " + e.err;
    return std::nullopt;
  }
  result.trackMs += track.elapsedMs();
  if (!lastGoodFrame) return std::nullopt;
  Eigen::Matrix4d m;
  if (ok && rt.type() == CV_64FC1 && rt.rows == 4 && rt.cols == 4) {
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) m(i, j) = rt.at<double>(i, j);
  }
  if (!ok || !m.allFinite()) {
    result.lostReason = std::string(trackingMethodName(options.method)) + " odometry failed";
    return std::nullopt;
  }
  return RigidTransform(m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>());
}

bool CameraTracker::Impl::healthy(const RigidTransform& relative, TrackingResult& result) const {
  const double moved = relative.translation().norm();
  const double turned = Eigen::AngleAxisd(relative.rotation()).angle() / kDegToRad;
  if (!relative.matrix().allFinite()) {
    result.lostReason = "alignment diverged (non-finite pose)";
  } else if (moved > options.maxTranslationJump) {
    result.lostReason = "pose jump " + describeLength(moved) + " above " +
                        describeLength(options.maxTranslationJump);
  } else if (turned > options.maxRotationJumpDeg) {
    std::ostringstream s;
    s.precision(3);
    s << "pose jump " << turned << " deg above " << options.maxRotationJumpDeg << " deg";
    result.lostReason = s.str();
  } else {
    return true;
  }
  return false;
}

void CameraTracker::Impl::integrate(const RgbdFrame& frame, const RigidTransform& pose,
                                    TrackingResult& result) {
  const cv::Mat color =
      options.volume.color && colorRegisteredToDepth(frame) ? frame.color : cv::Mat();
  const Stopwatch integrating;
  volume.integrate(frame.depth, frame.depthIntrinsics, pose, color);
  result.integrateMs = integrating.elapsedMs();
  result.integrated = true;
  lastGood = pose;
  model.reset();
}

CameraTracker::CameraTracker(const CameraTrackerOptions& options)
    : mImpl(std::make_unique<Impl>(options)) {}
CameraTracker::~CameraTracker() = default;
CameraTracker::CameraTracker(CameraTracker&&) noexcept = default;
CameraTracker& CameraTracker::operator=(CameraTracker&&) noexcept = default;

const CameraTrackerOptions& CameraTracker::options() const { return mImpl->options; }
TsdfVolume& CameraTracker::volume() { return mImpl->volume; }
const TsdfVolume& CameraTracker::volume() const { return mImpl->volume; }

TrackingResult CameraTracker::track(const RgbdFrame& frame) {
  Impl& s = *mImpl;
  s.checkFrame(frame);
  if (!s.firstIntrinsics) s.firstIntrinsics = frame.depthIntrinsics;
  const bool first = s.volume.framesIntegrated() == 0;
  if (first) {
    // The world frame: the pose of the first frame that is integrated.
    s.lastGood = frame.cameraToWorld ? *frame.cameraToWorld
                                     : s.lastGood.value_or(RigidTransform::identity());
  }
  if (s.options.method != TrackingMethod::Geomr && !s.odometry) {
    s.odometry = makeOdometry(s.options, frame.depthIntrinsics);
  }

  TrackingResult result;
  result.frame = frame.index;
  result.cameraToWorld = *s.lastGood;
  const Stopwatch preparing;
  const cv::Mat depth = s.trackingDepth(frame, result.validPixels);
  result.trackMs = preparing.elapsedMs();
  if (result.validPixels == 0) {
    result.lost = true;
    result.lostReason = "no valid depth in [" + describeLength(s.options.minDepth) + ", " +
                        describeLength(s.options.maxDepth) + "]";
    return result;
  }

  std::optional<RigidTransform> relative = RigidTransform::identity();
  cv::Ptr<cv::rgbd::OdometryFrame> cvFrame;
  if (s.options.method != TrackingMethod::Geomr) {
    relative = s.alignCv(depth, frame, cvFrame, result);
    if (first && cvFrame) relative = RigidTransform::identity();  // nothing to align to yet
  } else if (!first) {
    relative = s.alignGeomr(depth, frame, result);
  }
  if (!relative || !s.healthy(*relative, result)) {
    result.lost = true;
    return result;
  }
  const RigidTransform pose = *s.lastGood * *relative;
  try {
    s.integrate(frame, pose, result);
  } catch (const InputError& e) {
    // Nothing of the frame lies in the volume's range: the pose is kept, the frame is lost.
    result.lost = true;
    result.lostReason = std::string("not integrated: ") + e.what();
    return result;
  }
  result.cameraToWorld = pose;
  if (cvFrame) s.lastGoodFrame = cvFrame;
  return result;
}

}  // namespace geomr
