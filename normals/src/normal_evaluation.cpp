#include "geomr/normals/normal_evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/normals/normal_baselines.hpp"
#include "geomr/normals/plane_detection.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

inline bool isSet(const cv::Vec3f& n) { return n.dot(n) > 0.25f; }

inline float angleDeg(const cv::Vec3f& a, const cv::Vec3f& b) {
  // atan2 of |a x b| and a . b: accurate at small angles, unlike acos.
  const float s = std::sqrt(a.cross(b).dot(a.cross(b)));
  return static_cast<float>(std::atan2(s, a.dot(b)) * kRadToDeg);
}

cv::Vec3f rotate(const Eigen::Matrix3d& r, const cv::Vec3f& n) {
  const Eigen::Vector3d v = r * Eigen::Vector3d(n[0], n[1], n[2]);
  return cv::Vec3f(static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z()));
}

}  // namespace

// ---- statistics ---------------------------------------------------------------------------

void AngularErrorAccumulator::add(float errorDeg) {
  if (!std::isfinite(errorDeg)) return;
  const double e = std::clamp(static_cast<double>(errorDeg), 0.0, 180.0);
  ++mBins[static_cast<std::size_t>(e * kBinsPerDegree)];
  mSum += e;
  mSumSq += e * e;
  ++mCount;
  if (e < 5.0) ++mWithin5;
}

void AngularErrorAccumulator::add(const AngularErrorAccumulator& other) {
  for (std::size_t i = 0; i < mBins.size(); ++i) mBins[i] += other.mBins[i];
  mSum += other.mSum;
  mSumSq += other.mSumSq;
  mCount += other.mCount;
  mWithin5 += other.mWithin5;
}

AngularErrorStats AngularErrorAccumulator::stats() const {
  AngularErrorStats s;
  s.pixels = static_cast<std::size_t>(mCount);
  if (mCount == 0) return s;
  const double n = static_cast<double>(mCount);
  s.meanDeg = mSum / n;
  s.rmsDeg = std::sqrt(mSumSq / n);
  s.within5deg = static_cast<double>(mWithin5) / n;
  // Quantiles at bin centres: the value below which the share q of the errors lies.
  const auto quantile = [&](double q) {
    const double target = q * n;
    double cumulative = 0.0;
    for (std::size_t i = 0; i < mBins.size(); ++i) {
      cumulative += static_cast<double>(mBins[i]);
      if (cumulative >= target) return (static_cast<double>(i) + 0.5) / kBinsPerDegree;
    }
    return 180.0;
  };
  s.medianDeg = quantile(0.5);
  s.p95Deg = quantile(0.95);
  return s;
}

std::vector<std::uint64_t> AngularErrorAccumulator::coarseHistogram(int bins) const {
  std::vector<std::uint64_t> out(static_cast<std::size_t>(std::max(bins, 1)), 0);
  for (std::size_t i = 0; i < mBins.size(); ++i) {
    const std::size_t degree = std::min(i / kBinsPerDegree, out.size() - 1);
    out[degree] += mBins[i];
  }
  return out;
}

cv::Mat angularErrorMap(const cv::Mat& normals, const cv::Mat& reference, const cv::Mat& mask) {
  requireImage(normals, CV_32FC3, "angularErrorMap", "the normals");
  requireImage(reference, CV_32FC3, normals.size(), "angularErrorMap",
               "the reference (of the normals' size)");
  requireOptionalImage(mask, CV_8UC1, normals.size(), "angularErrorMap",
                       "the mask (of the normals' size)");
  cv::Mat out(normals.size(), CV_32FC1, cv::Scalar(kNan));
  for (int v = 0; v < normals.rows; ++v) {
    const cv::Vec3f* n = normals.ptr<cv::Vec3f>(v);
    const cv::Vec3f* r = reference.ptr<cv::Vec3f>(v);
    const std::uint8_t* m = mask.empty() ? nullptr : mask.ptr<std::uint8_t>(v);
    float* o = out.ptr<float>(v);
    for (int u = 0; u < normals.cols; ++u) {
      if ((m && !m[u]) || !isSet(n[u]) || !isSet(r[u])) continue;
      o[u] = angleDeg(n[u], r[u]);
    }
  }
  return out;
}

// ---- methods ------------------------------------------------------------------------------

const char* methodName(EvalMethod method) {
  switch (method) {
    case EvalMethod::Raw:
      return "raw";
    case EvalMethod::Gif:
      return "gif";
    case EvalMethod::Blended:
      return "blended";
    case EvalMethod::BlendedRnm:
      return "blended_rnm";
    case EvalMethod::PclCovariance:
      return "pcl_covariance";
    case EvalMethod::PclGradient:
      return "pcl_gradient";
    case EvalMethod::OpenCvFals:
      return "opencv_fals";
    case EvalMethod::OpenCvSri:
      return "opencv_sri";
  }
  return "unknown";
}

std::vector<EvalMethod> allEvalMethods() {
  return {EvalMethod::Raw,        EvalMethod::Gif,           EvalMethod::Blended,
          EvalMethod::BlendedRnm, EvalMethod::PclCovariance, EvalMethod::PclGradient,
          EvalMethod::OpenCvFals, EvalMethod::OpenCvSri};
}

EvalMethod parseEvalMethod(const std::string& name) {
  std::string known;
  for (EvalMethod m : allEvalMethods()) {
    if (name == methodName(m)) return m;
    known += std::string(known.empty() ? "" : ", ") + methodName(m);
  }
  throw InputError("unknown normal method '" + name + "' (expected one of " + known + ")");
}

// ---- evaluator ----------------------------------------------------------------------------

NormalEvaluator::NormalEvaluator(const NormalEvaluationOptions& options)
    : mOptions(options),
      mConditioner(options.conditioning),
      mBlended({options.normals, options.planes, options.blending}) {
  options.normals.validate();
  options.blending.validate();
  if (options.methods.empty()) throw PreconditionError("NormalEvaluator: no methods");
  if (!(options.referenceBand > 0.0)) {
    throw PreconditionError("NormalEvaluator: referenceBand must be > 0 metres");
  }
  for (EvalMethod m : options.methods) mResults[m];
}

namespace {

/// The reference normals and pixel categories of synthetic data: the ground truth, cropped as
/// the conditioned frame; plane pixels are labelled ones, structure pixels the others, both
/// where the ground truth and the conditioned depth are valid.
cv::Mat groundTruthReference(const NormalGroundTruth& truth, const ConditionedFrame& c,
                             FrameNormalEvaluation& out) {
  cv::Mat reference = truth.normals(c.crop).clone();
  const cv::Mat labels = truth.planeLabels(c.crop);
  out.structureMask = cv::Mat(c.depth.size(), CV_8UC1, cv::Scalar(0));
  for (int v = 0; v < reference.rows; ++v) {
    const cv::Vec3f* r = reference.ptr<cv::Vec3f>(v);
    const std::uint16_t* l = labels.ptr<std::uint16_t>(v);
    const float* d = c.depth.ptr<float>(v);
    for (int u = 0; u < reference.cols; ++u) {
      if (!isSet(r[u]) || !(d[u] > 0.0f)) continue;
      (l[u] > 0 ? out.planeMask : out.structureMask).at<std::uint8_t>(v, u) = 255;
    }
  }
  return reference;
}

/// The reference normals of real data: a robust fit of each detected plane on its raw points
/// (independent of every normal method); its labelled raw points within `band` metres of the fit
/// are the plane pixels (255 in `planeMask`) and get the fit's normal.
cv::Mat planeFitReference(const cv::Mat& rawDepth, const CameraIntrinsics& k,
                          const PlaneDetection& planes, double band, cv::Mat& planeMask) {
  std::vector<std::vector<Eigen::Vector3f>> points(planes.planes.size());
  for (int v = 0; v < rawDepth.rows; ++v) {
    const int* l = planes.labels.ptr<int>(v);
    const float* d = rawDepth.ptr<float>(v);
    for (int u = 0; u < rawDepth.cols; ++u) {
      if (l[u] < 0 || !(d[u] > 0.0f)) continue;
      points[l[u]].push_back(k.backproject(u, v, d[u]).cast<float>());
    }
  }
  std::vector<Plane> fits(planes.planes.size());
  for (std::size_t i = 0; i < fits.size(); ++i) {
    std::vector<Eigen::Vector3f> sample;
    const std::size_t stride = std::max<std::size_t>(1, points[i].size() / 20000);
    for (std::size_t j = 0; j < points[i].size(); j += stride) sample.push_back(points[i][j]);
    fits[i] = points[i].size() >= 3
                  ? refinePlane(sample, fitPlaneLeastSquares(sample), RobustLoss::Huber, 0.01)
                  : planes.planes[i];
  }
  cv::Mat reference(rawDepth.size(), CV_32FC3, cv::Scalar(0, 0, 0));
  for (int v = 0; v < rawDepth.rows; ++v) {
    const int* l = planes.labels.ptr<int>(v);
    const float* d = rawDepth.ptr<float>(v);
    cv::Vec3f* r = reference.ptr<cv::Vec3f>(v);
    std::uint8_t* m = planeMask.ptr<std::uint8_t>(v);
    for (int u = 0; u < rawDepth.cols; ++u) {
      if (l[u] < 0 || !(d[u] > 0.0f)) continue;
      const Plane& fit = fits[l[u]];
      if (std::abs(fit.distance(k.backproject(u, v, d[u]))) > band) continue;
      r[u] = detail::normalPixel(fit.normal);
      m[u] = 255;
    }
  }
  return reference;
}

/// Pixels of the current frame (depth, intrinsics k) that reproject into the previous frame's
/// depth within the tolerance (metres per metre of depth, plus that share): pairs of
/// (current, previous) row-major pixel indices.
std::vector<std::pair<int, int>> temporalMatches(const cv::Mat& depth, const CameraIntrinsics& k,
                                                 const RigidTransform& currentToPrevious,
                                                 const cv::Mat& previousDepth, double tolerance) {
  std::vector<std::pair<int, int>> matches;
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      if (!(d[u] > 0.0f)) continue;
      const Eigen::Vector3d p = currentToPrevious * k.backproject(u, v, d[u]);
      if (!(p.z() > 0.0)) continue;
      const Eigen::Vector2d q = k.project(p);
      const int pu = static_cast<int>(std::lround(q.x())),
                pv = static_cast<int>(std::lround(q.y()));
      if (pu < 0 || pv < 0 || pu >= k.width || pv >= k.height) continue;
      const float dp = previousDepth.at<float>(pv, pu);
      if (!(dp > 0.0f) || std::abs(dp - p.z()) > tolerance * (1.0 + p.z())) continue;
      matches.emplace_back(v * k.width + u, pv * k.width + pu);
    }
  }
  return matches;
}

}  // namespace

/// The normals of every method on one frame, with the wall time of each (normal estimation, plus
/// planes and blending where the method uses them), and the tracked planes.
struct NormalEvaluator::Estimates {
  std::map<EvalMethod, cv::Mat> normals;
  std::map<EvalMethod, double> ms;
  PlaneDetection planes;
};

FrameNormalEvaluation NormalEvaluator::addFrame(const RgbdFrame& frame,
                                                const NormalGroundTruth* groundTruth) {
  checkFrame(frame, groundTruth);
  mGroundTruth = groundTruth != nullptr;
  mPoses = frame.cameraToWorld.has_value() && mPoses.value_or(true);

  const ConditionedFrame c = mConditioner.process(frame);
  mConditioningMs += c.timings.totalMs;
  const cv::Mat raw = rawDepth(frame, c.crop);
  const Estimates estimates = estimate(c, raw);

  FrameNormalEvaluation out;
  out.index = c.index;
  out.color = c.color;
  out.planes = estimates.planes.planes.size();
  out.planeMask = cv::Mat(c.depth.size(), CV_8UC1, cv::Scalar(0));
  const cv::Mat reference = groundTruth ? groundTruthReference(*groundTruth, c, out)
                                        : planeFitReference(raw, c.intrinsics, estimates.planes,
                                                            mOptions.referenceBand, out.planeMask);
  scoreAngles(estimates, reference, out);
  scoreTemporalChange(c, estimates);
  ++mFrames;
  return out;
}

void NormalEvaluator::checkFrame(const RgbdFrame& frame,
                                 const NormalGroundTruth* groundTruth) const {
  const std::string who = "NormalEvaluator: frame " + std::to_string(frame.index);
  if (!frame.hasDepth()) throw InputError(who + " has no depth to evaluate");
  if (mGroundTruth && *mGroundTruth != (groundTruth != nullptr)) {
    throw InputError(who + ": ground truth is present for some frames only");
  }
  if (groundTruth) {
    const cv::Size full(frame.colorIntrinsics.width, frame.colorIntrinsics.height);
    requireImage(groundTruth->normals, CV_32FC3, full, who,
                 "the ground-truth normals (of the colour image's size)");
    requireImage(groundTruth->planeLabels, CV_16UC1, full, who,
                 "the ground-truth plane labels (of the colour image's size)");
  }
}

cv::Mat NormalEvaluator::rawDepth(const RgbdFrame& frame, const cv::Rect& crop) {
  if (!mRawConditioner) {
    DepthConditionerOptions raw = mOptions.conditioning;
    raw.fillHoles = false;
    raw.smooth = false;
    raw.cropRect = crop;
    mRawConditioner.emplace(raw);
  }
  return mRawConditioner->process(frame).depth;
}

NormalEvaluator::Estimates NormalEvaluator::estimate(const ConditionedFrame& c,
                                                     const cv::Mat& rawDepth) {
  const CameraIntrinsics& k = c.intrinsics;
  const auto wants = [&](EvalMethod m) { return mResults.count(m) > 0; };
  Estimates e;
  const PlaneBlendedNormals::Result blended = mBlended.process(c.depth, k, c.cameraToWorld);
  e.planes = blended.planes;
  e.normals[EvalMethod::Gif] = blended.depthNormals;
  e.ms[EvalMethod::Gif] = blended.normalsMs;
  e.normals[EvalMethod::Blended] = blended.normals;
  e.ms[EvalMethod::Blended] = blended.normalsMs + blended.planesMs + blended.blendMs;
  if (wants(EvalMethod::Raw)) {
    const Stopwatch stopwatch;
    e.normals[EvalMethod::Raw] = estimateNormals(rawDepth, k, mOptions.normals);
    e.ms[EvalMethod::Raw] = stopwatch.elapsedMs();
  }
  if (wants(EvalMethod::BlendedRnm)) {
    NormalBlendingOptions rnm = mOptions.blending;
    rnm.mode = BlendMode::Rnm;
    const Stopwatch stopwatch;
    const cv::Mat reference = planeNormalImage(e.planes.labels, e.planes.planes);
    e.normals[EvalMethod::BlendedRnm] = blendNormals(blended.depthNormals, reference, rnm);
    e.ms[EvalMethod::BlendedRnm] = blended.normalsMs + blended.planesMs + stopwatch.elapsedMs();
  }
  const cv::Mat& baselineDepth = mOptions.baselinesOnRawDepth ? rawDepth : c.depth;
  for (const auto& [method, baseline] :
       {std::pair{EvalMethod::PclCovariance, BaselineNormalMethod::PclCovariance},
        std::pair{EvalMethod::PclGradient, BaselineNormalMethod::PclAverage3DGradient},
        std::pair{EvalMethod::OpenCvFals, BaselineNormalMethod::OpenCvFals},
        std::pair{EvalMethod::OpenCvSri, BaselineNormalMethod::OpenCvSri}}) {
    if (!wants(method)) continue;
    const Stopwatch stopwatch;
    e.normals[method] =
        estimateNormalsBaseline(baselineDepth, k, baseline, mOptions.baselineWindow);
    e.ms[method] = stopwatch.elapsedMs();
  }
  return e;
}

void NormalEvaluator::scoreAngles(const Estimates& e, const cv::Mat& reference,
                                  FrameNormalEvaluation& out) {
  for (auto& [method, result] : mResults) {
    const cv::Mat& n = e.normals.at(method);
    cv::Mat error = angularErrorMap(n, reference, out.planeMask);
    for (int v = 0; v < error.rows; ++v) {
      const float* a = error.ptr<float>(v);
      for (int u = 0; u < error.cols; ++u) result.plane.add(a[u]);
    }
    if (!out.structureMask.empty()) {
      const cv::Mat structure = angularErrorMap(n, reference, out.structureMask);
      for (int v = 0; v < structure.rows; ++v) {
        const float* a = structure.ptr<float>(v);
        float* all = error.ptr<float>(v);
        for (int u = 0; u < structure.cols; ++u) {
          result.structure.add(a[u]);
          if (std::isfinite(a[u])) all[u] = a[u];
        }
      }
    }
    result.totalMs += e.ms.at(method);
    out.errorDeg[method] = error;
  }
}

void NormalEvaluator::scoreTemporalChange(const ConditionedFrame& c, const Estimates& e) {
  const CameraIntrinsics& k = c.intrinsics;
  if (mPrevious && mPrevious->k == k) {
    // Pixels of this frame reprojected into the previous one (poses, or a static camera without
    // them); the change of a method's normal in the world frame.
    const bool posed = c.cameraToWorld && mPrevious->pose;
    const RigidTransform currentToPrevious =
        posed ? mPrevious->pose->inverse() * *c.cameraToWorld : RigidTransform::identity();
    const Eigen::Matrix3d& rot = currentToPrevious.rotation();
    const std::vector<std::pair<int, int>> matches = temporalMatches(
        c.depth, k, currentToPrevious, mPrevious->depth, mOptions.temporalDepthTolerance);
    for (auto& [method, result] : mResults) {
      const cv::Mat& now = e.normals.at(method);
      const cv::Mat& before = mPrevious->normals.at(method);
      for (const auto& [i, j] : matches) {
        const cv::Vec3f a = now.at<cv::Vec3f>(i / k.width, i % k.width);
        const cv::Vec3f b = before.at<cv::Vec3f>(j / k.width, j % k.width);
        if (!isSet(a) || !isSet(b)) continue;
        result.temporalSumDeg += angleDeg(rotate(rot, a), b);
        ++result.temporalPixels;
      }
    }
  }
  Previous previous;
  previous.depth = c.depth;
  for (const auto& [method, result] : mResults) previous.normals[method] = e.normals.at(method);
  previous.pose = c.cameraToWorld;
  previous.k = k;
  mPrevious = std::move(previous);
}

// ---- pictures -----------------------------------------------------------------------------

cv::Mat renderErrorHeatmap(const cv::Mat& errorDeg, const cv::Mat& colorRgb, double maxDeg,
                           const std::string& title) {
  requireImage(errorDeg, CV_32FC1, "renderErrorHeatmap", "the error map (degrees)");
  requireImage(colorRgb, CV_8UC3, errorDeg.size(), "renderErrorHeatmap",
               "the colour (of the error map's size)");
  cv::Mat scaled(errorDeg.size(), CV_8UC1);
  for (int v = 0; v < errorDeg.rows; ++v) {
    const float* e = errorDeg.ptr<float>(v);
    std::uint8_t* s = scaled.ptr<std::uint8_t>(v);
    for (int u = 0; u < errorDeg.cols; ++u) {
      s[u] = std::isfinite(e[u])
                 ? static_cast<std::uint8_t>(std::lround(std::clamp(e[u] / maxDeg, 0.0, 1.0) * 255))
                 : 0;
    }
  }
  cv::Mat bgr;
  cv::applyColorMap(scaled, bgr, cv::COLORMAP_TURBO);
  cv::Mat heat;
  cv::cvtColor(bgr, heat, cv::COLOR_BGR2RGB);
  for (int v = 0; v < errorDeg.rows; ++v) {
    const float* e = errorDeg.ptr<float>(v);
    const cv::Vec3b* c = colorRgb.ptr<cv::Vec3b>(v);
    cv::Vec3b* h = heat.ptr<cv::Vec3b>(v);
    for (int u = 0; u < errorDeg.cols; ++u) {
      if (!std::isfinite(e[u])) h[u] = c[u] / 3;
    }
  }
  // Title above, legend bar with degree labels below.
  const int bar = 18, pad = 6, text = 18;
  cv::Mat out(heat.rows + 2 * text + bar + 3 * pad, heat.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(out, title, {pad, text}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  heat.copyTo(out(cv::Rect(0, text + pad, heat.cols, heat.rows)));
  const int y0 = text + 2 * pad + heat.rows;
  const int x0 = 40, x1 = heat.cols - 40;
  cv::Mat ramp(1, x1 - x0, CV_8UC1);
  for (int i = 0; i < ramp.cols; ++i)
    ramp.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i * 255 / (ramp.cols - 1));
  cv::Mat rampBgr, rampRgb;
  cv::applyColorMap(ramp, rampBgr, cv::COLORMAP_TURBO);
  cv::cvtColor(rampBgr, rampRgb, cv::COLOR_BGR2RGB);
  cv::resize(rampRgb, rampRgb, cv::Size(x1 - x0, bar), 0, 0, cv::INTER_NEAREST);
  rampRgb.copyTo(out(cv::Rect(x0, y0, x1 - x0, bar)));
  const int ticks = 6;
  for (int t = 0; t <= ticks; ++t) {
    const int x = x0 + (x1 - x0 - 1) * t / ticks;
    char label[32];
    std::snprintf(label, sizeof label, t == ticks ? ">=%.0f" : "%.0f", maxDeg * t / ticks);
    cv::line(out, {x, y0 + bar}, {x, y0 + bar + 3}, cv::Scalar(0, 0, 0));
    cv::putText(out, label, {x - 8, y0 + bar + text}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::putText(out, "deg", {x1 + 6, y0 + bar - 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return out;
}

cv::Mat renderErrorHistogram(const AngularErrorAccumulator& plane,
                             const AngularErrorAccumulator* structure, int maxDeg,
                             const std::string& title) {
  const int width = 480, height = 300, left = 50, right = 15, top = 30, bottom = 40;
  cv::Mat out(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const std::vector<std::uint64_t> a = plane.coarseHistogram(maxDeg + 1);
  const std::vector<std::uint64_t> b =
      structure ? structure->coarseHistogram(maxDeg + 1) : std::vector<std::uint64_t>();
  const auto shares = [](const std::vector<std::uint64_t>& h) {
    double total = 0;
    for (auto x : h) total += static_cast<double>(x);
    std::vector<double> s(h.size(), 0.0);
    for (std::size_t i = 0; i < h.size(); ++i) s[i] = total > 0 ? h[i] / total : 0.0;
    return s;
  };
  const std::vector<double> sa = shares(a), sb = shares(b);
  double peak = 0.01;
  for (double x : sa) peak = std::max(peak, x);
  for (double x : sb) peak = std::max(peak, x);
  const int plotW = width - left - right, plotH = height - top - bottom;
  const int bins = maxDeg + 1;
  const double binW = static_cast<double>(plotW) / bins;
  const auto drawBars = [&](const std::vector<double>& s, const cv::Scalar& colour, int offset) {
    for (int i = 0; i < static_cast<int>(s.size()); ++i) {
      const int h = static_cast<int>(std::lround(s[i] / peak * plotH));
      const int x = left + static_cast<int>(i * binW) + offset;
      cv::rectangle(out,
                    cv::Rect(x, top + plotH - h, std::max(1, static_cast<int>(binW / 2) - 1), h),
                    colour, cv::FILLED);
    }
  };
  drawBars(sa, cv::Scalar(40, 90, 200), 0);
  if (structure) drawBars(sb, cv::Scalar(230, 120, 30), static_cast<int>(binW / 2));
  cv::rectangle(out, cv::Rect(left, top, plotW, plotH), cv::Scalar(0, 0, 0));
  for (int t = 0; t <= maxDeg; t += 5) {
    const int x = left + static_cast<int>(t * binW);
    cv::line(out, {x, top + plotH}, {x, top + plotH + 4}, cv::Scalar(0, 0, 0));
    cv::putText(out, std::to_string(t), {x - 6, top + plotH + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::putText(out, "angular error (deg, 1-deg bins; last bin: all above)", {left, height - 6},
              cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  char peakLabel[32];
  std::snprintf(peakLabel, sizeof peakLabel, "%.0f%%", peak * 100);
  cv::putText(out, peakLabel, {4, top + 10}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  cv::putText(out, title, {left, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  cv::putText(out, "plane", {width - 120, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(40, 90, 200), 1, cv::LINE_AA);
  if (structure) {
    cv::putText(out, "structure", {width - 70, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(230, 120, 30), 1, cv::LINE_AA);
  }
  return out;
}

}  // namespace geomr
