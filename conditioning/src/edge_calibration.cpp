#include "geomr/conditioning/edge_calibration.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <ceres/ceres.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

/// The estimated parameters, relative to the nominal mapping: depth focal scale, principal point
/// offset (pixels), roll (radians, about the colour camera's optical axis) and translation x, y
/// (metres, colour camera frame), applied after the nominal depthToColor.
enum Parameter { kScale, kCx, kCy, kRoll, kTx, kTy, kParameterCount };
using Parameters = std::array<double, kParameterCount>;

constexpr Parameters kNominal{1.0, 0.0, 0.0, 0.0, 0.0, 0.0};

/// One occluding-contour pixel of a depth image: its undistorted pixel position under the nominal
/// depth intrinsics and its depth (metres).
struct ContourPoint {
  double u = 0.0, v = 0.0, z = 0.0;
};

/// What calibrate() needs of one frame.
struct FrameData {
  cv::Mat depth;         ///< CV_32FC1 metres, for the before / after measure
  cv::Mat edgeDistance;  ///< CV_32FC1 pixels, colorEdgeDistance() of the colour image
  std::vector<ContourPoint> points;
};

/// The nominal cameras and transform every frame shares.
struct Nominal {
  CameraIntrinsics depth, color;
  RigidTransform depthToColor;
};

inline double scalarPart(double v) { return v; }
template <typename T, int N>
double scalarPart(const ceres::Jet<T, N>& j) {
  return j.a;
}

/// Projects a contour point into the colour image with parameters `p` (pixels into `uv`); false
/// behind the colour camera.
template <typename T>
bool projectToColor(const Nominal& n, const T* p, const ContourPoint& c, T* uv) {
  using std::cos;
  using std::sin;
  const T z(c.z);
  const T xd = (T(c.u) - (T(n.depth.cx) + p[kCx])) / (T(n.depth.fx) * p[kScale]) * z;
  const T yd = (T(c.v) - (T(n.depth.cy) + p[kCy])) / (T(n.depth.fy) * p[kScale]) * z;
  const Eigen::Matrix3d& r = n.depthToColor.rotation();
  const Eigen::Vector3d& t = n.depthToColor.translation();
  const T x1 = T(r(0, 0)) * xd + T(r(0, 1)) * yd + T(r(0, 2)) * z + T(t[0]);
  const T y1 = T(r(1, 0)) * xd + T(r(1, 1)) * yd + T(r(1, 2)) * z + T(t[1]);
  const T z1 = T(r(2, 0)) * xd + T(r(2, 1)) * yd + T(r(2, 2)) * z + T(t[2]);
  if (!(scalarPart(z1) > 1e-3)) return false;
  const T cr = cos(p[kRoll]), sr = sin(p[kRoll]);
  T x = (cr * x1 - sr * y1 + p[kTx]) / z1;
  T y = (sr * x1 + cr * y1 + p[kTy]) / z1;
  if (n.color.hasDistortion()) {  // distortNormalised(), for jets
    const auto& d = n.color.distortion;
    const T r2 = x * x + y * y;
    const T radial = T(1.0) + r2 * (T(d[0]) + r2 * (T(d[1]) + r2 * T(d[4])));
    const T xd2 = x * radial + T(2.0 * d[2]) * x * y + T(d[3]) * (r2 + T(2.0) * x * x);
    y = y * radial + T(d[2]) * (r2 + T(2.0) * y * y) + T(2.0 * d[3]) * x * y;
    x = xd2;
  }
  uv[0] = T(n.color.fx) * x + T(n.color.cx);
  uv[1] = T(n.color.fy) * y + T(n.color.cy);
  return true;
}

/// The distance (pixels) from image position (x, y) to the nearest colour edge, bilinear in the
/// edge distance map; the clip distance outside the image.
template <typename T>
T sampleDistance(const cv::Mat& distance, const T& x, const T& y) {
  const double xs = scalarPart(x), ys = scalarPart(y);
  if (!(xs >= 0.0 && ys >= 0.0 && xs <= distance.cols - 1 && ys <= distance.rows - 1)) {
    return T(EdgeAlignmentDefinition::kMaxDistancePx);
  }
  const int x0 = std::min(static_cast<int>(xs), distance.cols - 2);
  const int y0 = std::min(static_cast<int>(ys), distance.rows - 2);
  const T ax = x - T(x0), ay = y - T(y0);
  const float* r0 = distance.ptr<float>(y0) + x0;
  const float* r1 = distance.ptr<float>(y0 + 1) + x0;
  return (T(1.0) - ay) * ((T(1.0) - ax) * T(r0[0]) + ax * T(r0[1])) +
         ay * ((T(1.0) - ax) * T(r1[0]) + ax * T(r1[1]));
}

/// Residual of one contour point: the colour-edge distance at its projection (pixels).
struct ContourResidual {
  const Nominal* nominal;
  const cv::Mat* distance;
  ContourPoint point;

  template <typename T>
  bool operator()(const T* p, T* residual) const {
    T uv[2];
    residual[0] = projectToColor(*nominal, p, point, uv)
                      ? sampleDistance(*distance, uv[0], uv[1])
                      : T(EdgeAlignmentDefinition::kMaxDistancePx);
    return true;
  }
};

/// The principal point's prior: its offset from the nominal one over the prior's sigma.
struct PrincipalPointPrior {
  double sigmaPx;

  template <typename T>
  bool operator()(const T* p, T* residual) const {
    residual[0] = p[kCx] / T(sigmaPx);
    residual[1] = p[kCy] / T(sigmaPx);
    return true;
  }
};

/// The contour point of contour pixel `q` of `depth`: the jump lies between the pixel and its
/// farther 4-neighbours, so the point moves half a pixel towards each (towards none where they
/// lie on both sides, a one-pixel-wide structure).
ContourPoint subpixelContour(const cv::Mat& depth, const cv::Point& q) {
  const float z = depth.at<float>(q);
  const auto far = [&](int dx, int dy) {
    const int x = q.x + dx, y = q.y + dy;
    return x >= 0 && y >= 0 && x < depth.cols && y < depth.rows &&
           isOccludingJump(z, depth.at<float>(y, x));
  };
  const double dx = 0.5 * (static_cast<int>(far(1, 0)) - static_cast<int>(far(-1, 0)));
  const double dy = 0.5 * (static_cast<int>(far(0, 1)) - static_cast<int>(far(0, -1)));
  return {q.x + dx, q.y + dy, static_cast<double>(z)};
}

/// Cauchy's rho of a squared residual, as ceres::CauchyLoss(scale) computes it.
double cauchy(double squared, double scale) {
  return scale * scale * std::log1p(squared / (scale * scale));
}

CameraIntrinsics depthIntrinsicsOf(const Nominal& n, const Parameters& p) {
  CameraIntrinsics k = n.depth;
  k.fx *= p[kScale];
  k.fy *= p[kScale];
  k.cx += p[kCx];
  k.cy += p[kCy];
  return k;
}

RigidTransform depthToColorOf(const Nominal& n, const Parameters& p) {
  const Eigen::Matrix3d roll =
      Eigen::AngleAxisd(p[kRoll], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const RigidTransform delta(roll, Eigen::Vector3d(p[kTx], p[kTy], 0.0));
  return delta * n.depthToColor;
}

bool sameTransform(const RigidTransform& a, const RigidTransform& b) {
  return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff() < 1e-9;
}

}  // namespace

void EdgeCalibrationOptions::validate() const {
  std::ostringstream s;
  if (!(focalScaleRange >= 0.0 && focalScaleRange < 0.5)) {
    s << "focalScaleRange = " << focalScaleRange << " (expected 0..0.5)";
  } else if (!(focalScaleStep > 0.0)) {
    s << "focalScaleStep = " << focalScaleStep << " (expected > 0)";
  } else if (!(translationRange >= 0.0 && translationRange <= 1.0)) {
    s << "translationRange = " << translationRange << " (expected 0..1 metres)";
  } else if (!(translationStep > 0.0)) {
    s << "translationStep = " << translationStep << " (expected > 0 metres)";
  } else if (!(lossScalePx > 0.0)) {
    s << "lossScalePx = " << lossScalePx << " (expected > 0 pixels)";
  } else if (!(principalPointPriorPx > 0.0)) {
    s << "principalPointPriorPx = " << principalPointPriorPx << " (expected > 0 pixels)";
  } else if (solverStarts < 1) {
    s << "solverStarts = " << solverStarts << " (expected >= 1)";
  } else if (maxIterations < 1) {
    s << "maxIterations = " << maxIterations << " (expected >= 1)";
  } else if (maxPointsPerFrame < 1) {
    s << "maxPointsPerFrame = " << maxPointsPerFrame << " (expected >= 1)";
  } else if (minFrames < 1) {
    s << "minFrames = " << minFrames << " (expected >= 1)";
  } else if (minContourPoints < 1) {
    s << "minContourPoints = " << minContourPoints << " (expected >= 1)";
  } else if (!(minDepthRatio >= 1.0)) {
    s << "minDepthRatio = " << minDepthRatio << " (expected >= 1)";
  }
  if (!s.str().empty()) throw PreconditionError("EdgeCalibrationOptions: " + s.str());
}

struct EdgeCalibrator::Impl {
  EdgeCalibrationOptions options;
  std::optional<Nominal> nominal;
  std::vector<FrameData> frames;

  /// Mean robust cost per point of `p` over every `stride`-th point.
  double meanCost(const Parameters& p, std::size_t stride) const;
  /// The best local minima of the grid (focal scale x translation x, y) about the nominal
  /// mapping, best first, at most options.solverStarts.
  std::vector<Parameters> gridSearch(EdgeCalibrationStats& stats) const;
  /// Levenberg-Marquardt from `start`.
  Parameters refine(const Parameters& start, EdgeCalibrationStats& stats) const;
  /// The edge-alignment measure of the depth mapped with `k` and `t`, mean over frames.
  double alignment(const CameraIntrinsics& k, const RigidTransform& t) const;
  /// Throws InputError when the frames do not constrain the mapping.
  void requireConstrained(std::size_t points) const;
};

double EdgeCalibrator::Impl::meanCost(const Parameters& p, std::size_t stride) const {
  double sum = 0.0;
  std::size_t n = 0;
  for (const FrameData& f : frames) {
    for (std::size_t i = 0; i < f.points.size(); i += stride) {
      double uv[2];
      const double d = projectToColor(*nominal, p.data(), f.points[i], uv)
                           ? sampleDistance(f.edgeDistance, uv[0], uv[1])
                           : EdgeAlignmentDefinition::kMaxDistancePx;
      sum += cauchy(d * d, options.lossScalePx);
      ++n;
    }
  }
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

std::vector<Parameters> EdgeCalibrator::Impl::gridSearch(EdgeCalibrationStats& stats) const {
  constexpr std::size_t kGridPoints = 30000;  ///< points per evaluation, enough for a coarse cost
  const std::size_t stride = std::max<std::size_t>(1, stats.contourPoints / kGridPoints);
  const EdgeCalibrationOptions& o = options;
  const int scales = static_cast<int>(std::floor(o.focalScaleRange / o.focalScaleStep));
  const int shifts = static_cast<int>(std::floor(o.translationRange / o.translationStep));
  const int ns = 2 * scales + 1, nt = 2 * shifts + 1;
  const auto at = [&](int s, int tx, int ty) {
    Parameters p = kNominal;
    p[kScale] = 1.0 + (s - scales) * o.focalScaleStep;
    p[kTx] = (tx - shifts) * o.translationStep;
    p[kTy] = (ty - shifts) * o.translationStep;
    return p;
  };
  std::vector<double> cost(static_cast<std::size_t>(ns * nt * nt));
  const auto index = [&](int s, int tx, int ty) { return (s * nt + tx) * nt + ty; };
  for (int s = 0; s < ns; ++s) {
    for (int tx = 0; tx < nt; ++tx) {
      for (int ty = 0; ty < nt; ++ty) cost[index(s, tx, ty)] = meanCost(at(s, tx, ty), stride);
    }
  }
  stats.gridEvaluations = static_cast<int>(cost.size());
  // The grid's local minima (over the 26 neighbours), best first: the starts of the solver.
  std::vector<std::pair<double, Parameters>> minima;
  for (int s = 0; s < ns; ++s) {
    for (int tx = 0; tx < nt; ++tx) {
      for (int ty = 0; ty < nt; ++ty) {
        const double c = cost[index(s, tx, ty)];
        bool minimum = true;
        for (int ds = -1; ds <= 1 && minimum; ++ds) {
          for (int dx = -1; dx <= 1 && minimum; ++dx) {
            for (int dy = -1; dy <= 1 && minimum; ++dy) {
              const int s2 = s + ds, x2 = tx + dx, y2 = ty + dy;
              if (s2 < 0 || x2 < 0 || y2 < 0 || s2 >= ns || x2 >= nt || y2 >= nt) continue;
              if (cost[index(s2, x2, y2)] < c) minimum = false;
            }
          }
        }
        if (minimum) minima.emplace_back(c, at(s, tx, ty));
      }
    }
  }
  std::sort(minima.begin(), minima.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Parameters> starts;
  for (const auto& m : minima) {
    if (starts.size() == static_cast<std::size_t>(o.solverStarts)) break;
    starts.push_back(m.second);
  }
  return starts;
}

Parameters EdgeCalibrator::Impl::refine(const Parameters& start,
                                        EdgeCalibrationStats& stats) const {
  Parameters p = start;
  ceres::Problem::Options problemOptions;
  problemOptions.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problemOptions);
  // Each residual weighs 1 / N: the cost is the mean per point, whatever the number of frames.
  ceres::ScaledLoss loss(new ceres::CauchyLoss(options.lossScalePx),
                         1.0 / static_cast<double>(stats.contourPoints), ceres::TAKE_OWNERSHIP);
  for (const FrameData& f : frames) {
    for (const ContourPoint& c : f.points) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ContourResidual, 1, kParameterCount>(
                                   new ContourResidual{&*nominal, &f.edgeDistance, c}),
                               &loss, p.data());
    }
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PrincipalPointPrior, 2, kParameterCount>(
                               new PrincipalPointPrior{options.principalPointPriorPx}),
                           nullptr, p.data());
  problem.SetParameterLowerBound(p.data(), kScale, 0.5);
  problem.SetParameterUpperBound(p.data(), kScale, 2.0);
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = options.maxIterations;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  stats.solverIterations = static_cast<int>(summary.iterations.size());
  stats.converged = summary.termination_type == ceres::CONVERGENCE;
  stats.initialCost = 2.0 * summary.initial_cost;
  stats.finalCost = 2.0 * summary.final_cost;
  return p;
}

double EdgeCalibrator::Impl::alignment(const CameraIntrinsics& k, const RigidTransform& t) const {
  double sum = 0.0;
  int n = 0;
  for (const FrameData& f : frames) {
    const MappedDepth mapped = mapDepthToColor(f.depth, k, nominal->color, t);
    const EdgeAlignment a = contourAlignment(occludingContours(mapped.depth), f.edgeDistance);
    if (a.edgePixels == 0) continue;
    sum += a.meanDistancePx;
    ++n;
  }
  return n > 0 ? sum / n : std::nan("");
}

void EdgeCalibrator::Impl::requireConstrained(std::size_t points) const {
  const std::string what = "edge calibration: ";
  if (frames.size() < static_cast<std::size_t>(options.minFrames)) {
    throw InputError(what + std::to_string(frames.size()) +
                     " frames with depth and colour (expected at least " +
                     std::to_string(options.minFrames) + ")");
  }
  if (points < static_cast<std::size_t>(options.minContourPoints)) {
    throw InputError(what + "only " + std::to_string(points) + " occluding-contour points in " +
                     std::to_string(frames.size()) + " frames (expected at least " +
                     std::to_string(options.minContourPoints) +
                     "): the frames do not constrain the mapping (a flat scene?)");
  }
  std::vector<double> depths;
  for (const FrameData& f : frames) {
    for (const ContourPoint& c : f.points) depths.push_back(c.z);
  }
  const auto at = [&depths](double q) {
    auto it = depths.begin() + static_cast<std::ptrdiff_t>(q * (depths.size() - 1));
    std::nth_element(depths.begin(), it, depths.end());
    return *it;
  };
  const double near = at(0.1), far = at(0.9);
  if (far < options.minDepthRatio * near) {
    std::ostringstream s;
    s << what << "occluding contours lie at one depth (" << near << " to " << far
      << " m, expected a far / near ratio of at least " << options.minDepthRatio
      << "): translation and principal point cannot be told apart";
    throw InputError(s.str());
  }
}

EdgeCalibrator::EdgeCalibrator(const EdgeCalibrationOptions& options)
    : mImpl(std::make_unique<Impl>()) {
  options.validate();
  mImpl->options = options;
}

EdgeCalibrator::~EdgeCalibrator() = default;
EdgeCalibrator::EdgeCalibrator(EdgeCalibrator&&) noexcept = default;
EdgeCalibrator& EdgeCalibrator::operator=(EdgeCalibrator&&) noexcept = default;

void EdgeCalibrator::addFrame(const RgbdFrame& frame) {
  if (!frame.hasDepth() || frame.color.empty()) return;
  const std::string where = "edge calibration, frame " + std::to_string(frame.index);
  if (!mImpl->nominal) {
    frame.depthIntrinsics.validate(where + " depth intrinsics");
    frame.colorIntrinsics.validate(where + " colour intrinsics");
    if (!frame.depthToColor.matrix().allFinite()) {
      throw InputError(where + ": depthToColor is not finite");
    }
    mImpl->nominal = Nominal{frame.depthIntrinsics, frame.colorIntrinsics, frame.depthToColor};
  }
  const Nominal& n = *mImpl->nominal;
  if (!(frame.depthIntrinsics == n.depth) || !(frame.colorIntrinsics == n.color) ||
      !sameTransform(frame.depthToColor, n.depthToColor)) {
    throw InputError(where + ": intrinsics or depthToColor differ from the first frame's");
  }
  requireImage(frame.depth, CV_32FC1, cv::Size(n.depth.width, n.depth.height), where,
               "the depth (of the depth intrinsics' size)");
  requireImage(frame.color, CV_8UC3, cv::Size(n.color.width, n.color.height), where,
               "the colour (of the colour intrinsics' size)");

  FrameData data;
  data.depth = frame.depth.clone();
  data.edgeDistance = colorEdgeDistance(frame.color);
  std::vector<cv::Point> pixels;
  cv::findNonZero(occludingContours(frame.depth), pixels);
  const std::size_t stride = std::max<std::size_t>(
      1, (pixels.size() + mImpl->options.maxPointsPerFrame - 1) / mImpl->options.maxPointsPerFrame);
  for (std::size_t i = 0; i < pixels.size(); i += stride) {
    ContourPoint c = subpixelContour(frame.depth, pixels[i]);
    if (n.depth.hasDistortion()) {  // the pixel the nominal pinhole camera would see
      const Eigen::Vector3d ray = n.depth.backproject(c.u, c.v, 1.0);
      c.u = n.depth.fx * ray[0] + n.depth.cx;
      c.v = n.depth.fy * ray[1] + n.depth.cy;
    }
    data.points.push_back(c);
  }
  mImpl->frames.push_back(std::move(data));
}

std::size_t EdgeCalibrator::frames() const { return mImpl->frames.size(); }

EdgeCalibration EdgeCalibrator::calibrate() const {
  const Impl& m = *mImpl;
  EdgeCalibrationStats stats;
  stats.frames = m.frames.size();
  for (const FrameData& f : m.frames) stats.contourPoints += f.points.size();
  m.requireConstrained(stats.contourPoints);

  // Real sequences have several basins (7-Scenes: the grid's best minimum is a wrong focal scale
  // with a large vertical translation): refine from each start, keep the lowest final cost. The
  // grid's global minimum is a local one, so there is at least one start.
  std::optional<std::pair<Parameters, EdgeCalibrationStats>> best;
  int starts = 0;
  for (const Parameters& start : m.gridSearch(stats)) {
    EdgeCalibrationStats run = stats;
    const Parameters q = m.refine(start, run);
    ++starts;
    if (!best || run.finalCost < best->second.finalCost) best.emplace(q, run);
  }
  const Parameters p = best->first;
  stats = best->second;
  stats.solverStarts = starts;
  stats.focalScale = p[kScale];
  stats.rollRadians = p[kRoll];

  EdgeCalibration result;
  result.colorIntrinsics = m.nominal->color;
  result.depthIntrinsics = depthIntrinsicsOf(*m.nominal, p);
  result.depthToColor = depthToColorOf(*m.nominal, p);
  result.alignmentBeforePx = m.alignment(m.nominal->depth, m.nominal->depthToColor);
  result.alignmentAfterPx = m.alignment(result.depthIntrinsics, result.depthToColor);
  result.stats = stats;
  return result;
}

EdgeCalibration calibrateDepthToColor(const std::vector<RgbdFrame>& frames,
                                      const EdgeCalibrationOptions& options) {
  EdgeCalibrator calibrator(options);
  for (const RgbdFrame& f : frames) calibrator.addFrame(f);
  return calibrator.calibrate();
}

}  // namespace geomr
