// Main light from RGB-D with Ceres (robust Cauchy loss), several starts, temporal smoothing.

#include "geomr/lighting/light_estimation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <ceres/ceres.h>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

/// r = a + b smax(n . l(theta, phi)) - I, with smax(x) = (x + sqrt(x^2 + eps^2)) / 2, a smooth
/// max(0, x) so the solver sees a gradient at the terminator.
struct LambertResidual {
  Eigen::Vector3d n;
  double intensity;
  template <typename T>
  bool operator()(const T* const angles, const T* const ab, T* residual) const {
    const T st = sin(angles[0]);
    const T l[3] = {st * cos(angles[1]), st * sin(angles[1]), cos(angles[0])};
    const T x = T(n.x()) * l[0] + T(n.y()) * l[1] + T(n.z()) * l[2];
    const T eps(0.05);
    const T smax = T(0.5) * (x + sqrt(x * x + eps * eps));
    residual[0] = ab[0] + ab[1] * smax - T(intensity);
    return true;
  }
};

Eigen::Vector3f fromAngles(double theta, double phi) {
  return Eigen::Vector3f(static_cast<float>(std::sin(theta) * std::cos(phi)),
                         static_cast<float>(std::sin(theta) * std::sin(phi)),
                         static_cast<float>(std::cos(theta)));
}

}  // namespace

void LightEstimationOptions::validate() const {
  if (stride < 1 || !(cauchyScale > 0.0f) || !(assumedAlbedo > 0.0f && assumedAlbedo <= 1.0f) ||
      !(smoothing > 0.0f && smoothing <= 1.0f) || minSamples < 10) {
    throw PreconditionError("LightEstimationOptions: invalid values");
  }
  camera.validate();
}

std::optional<LightEstimate> estimateMainLight(const cv::Mat& color, const cv::Mat& depth,
                                               const cv::Mat& normals,
                                               const LightEstimationOptions& o,
                                               const std::optional<Eigen::Vector3f>& start) {
  o.validate();
  requireImage(depth, CV_32FC1, "estimateMainLight", "the depth");
  requireImage(color, CV_8UC3, depth.size(), "estimateMainLight", "the colour image");
  requireImage(normals, CV_32FC3, depth.size(), "estimateMainLight", "the normals");
  struct Sample {
    Eigen::Vector3d n;
    double i;
  };
  std::vector<Sample> samples;
  for (int y = 0; y < depth.rows; y += o.stride) {
    for (int x = 0; x < depth.cols; x += o.stride) {
      if (!(depth.at<float>(y, x) > 0.0f)) continue;
      const cv::Vec3f n = normals.at<cv::Vec3f>(y, x);
      if (n.dot(n) < 0.5f) continue;
      const cv::Vec3f radiance = o.camera.pixelRadiance(color.at<cv::Vec3b>(y, x));
      samples.push_back({Eigen::Vector3d(n[0], n[1], n[2]), luminance709(radiance)});
    }
  }
  if (static_cast<int>(samples.size()) < o.minSamples) return std::nullopt;
  std::optional<LightEstimate> best;
  // Starts: lights from above-front, left, right, behind (camera frame, y down).
  std::vector<std::array<double, 2>> starts = {
      {2.3, -1.57}, {2.0, -2.6}, {2.0, -0.5}, {1.2, -1.57}, {2.8, 0.0}};
  if (start) {
    const Eigen::Vector3f d = start->normalized();
    starts.push_back({std::acos(std::clamp(static_cast<double>(d.z()), -1.0, 1.0)),
                      std::atan2(static_cast<double>(d.y()), static_cast<double>(d.x()))});
  }
  for (const auto& s : starts) {
    double angles[2] = {s[0], s[1]};
    double ab[2] = {0.1, 0.3};
    ceres::Problem problem;
    for (const auto& sample : samples) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<LambertResidual, 1, 2, 2>(
                                   new LambertResidual{sample.n, sample.i}),
                               new ceres::CauchyLoss(o.cauchyScale), angles, ab);
    }
    problem.SetParameterLowerBound(ab, 0, 0.0);
    problem.SetParameterLowerBound(ab, 1, 0.0);
    ceres::Solver::Options so;
    so.max_num_iterations = 30;
    so.linear_solver_type = ceres::DENSE_QR;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) continue;
    if (!best || summary.final_cost < best->finalCost) {
      LightEstimate e;
      e.towardsLight = fromAngles(angles[0], angles[1]).normalized();
      e.a = static_cast<float>(ab[0]);
      e.b = static_cast<float>(ab[1]);
      e.illuminance = static_cast<float>(M_PI * ab[1] / o.assumedAlbedo);
      e.ambientRadiance = static_cast<float>(ab[0] / o.assumedAlbedo);
      e.finalCost = summary.final_cost;
      e.samples = static_cast<int>(samples.size());
      best = e;
    }
  }
  return best;
}

MainLightTracker::MainLightTracker(const LightEstimationOptions& options) : mOptions(options) {
  options.validate();
}

std::optional<LightEstimate> MainLightTracker::update(const cv::Mat& color, const cv::Mat& depth,
                                                      const cv::Mat& normals,
                                                      const Eigen::Matrix3f& cameraToWorld) {
  std::optional<Eigen::Vector3f> start;
  if (mState) start = cameraToWorld.transpose() * mState->towardsLight;  // warm start
  std::optional<LightEstimate> e = estimateMainLight(color, depth, normals, mOptions, start);
  if (!e) return mState;
  e->towardsLight = (cameraToWorld * e->towardsLight).normalized();
  if (!mState) {
    mState = e;
    return mState;
  }
  const float s = mOptions.smoothing;
  LightEstimate& m = *mState;
  m.towardsLight = ((1.0f - s) * m.towardsLight + s * e->towardsLight).normalized();
  m.illuminance = (1.0f - s) * m.illuminance + s * e->illuminance;
  m.ambientRadiance = (1.0f - s) * m.ambientRadiance + s * e->ambientRadiance;
  m.a = (1.0f - s) * m.a + s * e->a;
  m.b = (1.0f - s) * m.b + s * e->b;
  m.finalCost = e->finalCost;
  m.samples = e->samples;
  return mState;
}

}  // namespace geomr
