#include "geomr/core/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numeric>
#include <sstream>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"

namespace geomr {

namespace {

constexpr double kQuaternionNormTolerance = 1e-3;
constexpr double kRadToDeg = 180.0 / M_PI;

std::string where(const std::string& path, int line) {
  return "TUM trajectory '" + path + "':" + std::to_string(line);
}

/// The whitespace-separated numbers of `line`; throws InputError naming `what` for a token that
/// is not a finite number.
std::vector<double> parseNumbers(const std::string& line, const std::string& what) {
  std::istringstream tokens(line);
  std::vector<double> values;
  std::string token;
  while (tokens >> token) {
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') {
      throw InputError(what + ": '" + token + "' is not a number");
    }
    if (!std::isfinite(v)) throw InputError(what + ": '" + token + "' is not finite");
    values.push_back(v);
  }
  return values;
}

StampedPose parsePoseLine(const std::string& line, const std::string& what) {
  const std::vector<double> v = parseNumbers(line, what);
  if (v.size() != 8) {
    throw InputError(what + ": expected 8 numbers (t tx ty tz qx qy qz qw), got " +
                     std::to_string(v.size()));
  }
  const double norm = std::sqrt(v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7]);
  if (std::abs(norm - 1.0) > kQuaternionNormTolerance) {
    std::ostringstream s;
    s << what << ": quaternion norm " << norm << " is not 1 (expected within "
      << kQuaternionNormTolerance << ")";
    throw InputError(s.str());
  }
  return {v[0], RigidTransform::fromQuaternion(v[4], v[5], v[6], v[7], {v[1], v[2], v[3]}, what)};
}

double rmse(const std::vector<double>& values) {
  double sum = 0.0;
  for (double v : values) sum += v * v;
  return values.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(values.size()));
}

double mean(const std::vector<double>& values) {
  return values.empty() ? 0.0
                        : std::accumulate(values.begin(), values.end(), 0.0) /
                              static_cast<double>(values.size());
}

double median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2 == 1) return values[mid];
  return 0.5 * (values[mid] + *std::max_element(values.begin(), values.begin() + mid));
}

/// Horn's closed-form rigid alignment (no scale) of the estimated positions onto the ground
/// truth, by Umeyama's SVD formulation (Eigen::umeyama).
RigidTransform alignPositions(const Eigen::Matrix3Xd& estimate, const Eigen::Matrix3Xd& truth) {
  const Eigen::Matrix4d m = Eigen::umeyama(estimate, truth, false);
  return {m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>()};
}

/// Rotation angle of `r` in radians, robust near 0 and pi.
double rotationAngle(const Eigen::Matrix3d& r) {
  return Eigen::AngleAxisd(Eigen::Quaterniond(r).normalized()).angle();
}

}  // namespace

void writeTumTrajectory(const std::string& path, const Trajectory& trajectory) {
  std::string text = "# GeoMR trajectory: t tx ty tz qx qy qz qw (depth camera to world, m)\n";
  char line[256];
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    const StampedPose& p = trajectory[i];
    if (!std::isfinite(p.t) || (i > 0 && !(p.t > trajectory[i - 1].t))) {
      throw PreconditionError("writeTumTrajectory: t of pose " + std::to_string(i) +
                              " must be finite and above the previous pose's");
    }
    Eigen::Quaterniond q(p.cameraToWorld.rotation());
    q.normalize();
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();
    const Eigen::Vector3d& t = p.cameraToWorld.translation();
    std::snprintf(line, sizeof line, "%.6f %.7f %.7f %.7f %.9f %.9f %.9f %.9f\n", p.t, t.x(), t.y(),
                  t.z(), q.x(), q.y(), q.z(), q.w());
    text += line;
  }
  writeTextAtomic(path, text);
}

Trajectory readTumTrajectory(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("TUM trajectory '" + path + "' cannot be opened");
  Trajectory trajectory;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::size_t start = line.find_first_not_of(" \t\r");
    if (start == std::string::npos || line[start] == '#') continue;
    const std::string what = where(path, number);
    StampedPose pose = parsePoseLine(line, what);
    if (!trajectory.empty() && !(pose.t > trajectory.back().t)) {
      throw InputError(what + ": t does not increase (poses must be in time order)");
    }
    trajectory.push_back(std::move(pose));
  }
  if (in.bad()) throw InputError("TUM trajectory '" + path + "' cannot be read");
  if (trajectory.empty()) throw InputError("TUM trajectory '" + path + "' holds no pose");
  return trajectory;
}

void TrajectoryAssociationOptions::validate() const {
  if (!(std::isfinite(maxTimeDifference) && maxTimeDifference >= 0.0)) {
    throw PreconditionError("TrajectoryAssociationOptions: max time difference " +
                            std::to_string(maxTimeDifference) + " s must be finite and >= 0");
  }
}

std::vector<std::pair<std::size_t, std::size_t>> associateTrajectories(
    const Trajectory& a, const Trajectory& b, const TrajectoryAssociationOptions& options) {
  options.validate();
  struct Candidate {
    double difference;
    std::size_t i, j;
  };
  std::vector<Candidate> candidates;
  const bool frames = options.time == TrajectoryTime::FrameNumber;
  const double window = frames ? 0.5 : options.maxTimeDifference;
  // Both are sorted: the candidates of a[i] lie in a sliding window of b.
  std::size_t first = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    while (first < b.size() && b[first].t < a[i].t - window) ++first;
    for (std::size_t j = first; j < b.size() && b[j].t <= a[i].t + window; ++j) {
      const double d =
          frames ? std::abs(std::round(a[i].t) - std::round(b[j].t)) : std::abs(a[i].t - b[j].t);
      if (frames ? d == 0.0 : d <= window) candidates.push_back({d, i, j});
    }
  }
  std::stable_sort(
      candidates.begin(), candidates.end(),
      [](const Candidate& x, const Candidate& y) { return x.difference < y.difference; });
  std::vector<bool> usedA(a.size()), usedB(b.size());
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (const Candidate& c : candidates) {
    if (usedA[c.i] || usedB[c.j]) continue;
    usedA[c.i] = usedB[c.j] = true;
    pairs.emplace_back(c.i, c.j);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

TrajectoryErrors evaluateTrajectory(const Trajectory& estimate, const Trajectory& groundTruth,
                                    const TrajectoryAssociationOptions& options) {
  const auto pairs = associateTrajectories(estimate, groundTruth, options);
  if (pairs.size() < 2) {
    throw InputError("trajectory evaluation: " + std::to_string(pairs.size()) +
                     " poses associated with the ground truth (expected at least 2)");
  }
  TrajectoryErrors e;
  e.pairs = pairs.size();

  Eigen::Matrix3Xd p(3, pairs.size()), q(3, pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    p.col(k) = estimate[pairs[k].first].cameraToWorld.translation();
    q.col(k) = groundTruth[pairs[k].second].cameraToWorld.translation();
  }
  e.alignment = alignPositions(p, q);
  std::vector<double> ate(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k)
    ate[k] = (e.alignment * p.col(k) - q.col(k)).norm();
  e.ateRmse = rmse(ate);
  e.ateMean = mean(ate);
  e.ateMedian = median(ate);
  e.ateMax = *std::max_element(ate.begin(), ate.end());

  std::vector<double> translation, rotation;
  for (std::size_t k = 0; k + 1 < pairs.size(); ++k) {
    const RigidTransform& p0 = estimate[pairs[k].first].cameraToWorld;
    const RigidTransform& p1 = estimate[pairs[k + 1].first].cameraToWorld;
    const RigidTransform& q0 = groundTruth[pairs[k].second].cameraToWorld;
    const RigidTransform& q1 = groundTruth[pairs[k + 1].second].cameraToWorld;
    const RigidTransform error = (q0.inverse() * q1).inverse() * (p0.inverse() * p1);
    translation.push_back(error.translation().norm());
    rotation.push_back(rotationAngle(error.rotation()) * kRadToDeg);
  }
  e.rpePairs = translation.size();
  e.rpeTranslationRmse = rmse(translation);
  e.rpeTranslationMean = mean(translation);
  e.rpeRotationRmseDeg = rmse(rotation);
  e.rpeRotationMeanDeg = mean(rotation);
  return e;
}

}  // namespace geomr
