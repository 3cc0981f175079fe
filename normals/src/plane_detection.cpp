#include "geomr/normals/plane_detection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include <ceres/ceres.h>
#include <ceres/sphere_manifold.h>
#include <pcl/features/integral_image_normal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/segmentation/organized_multi_plane_segmentation.h>
#include <Eigen/Eigenvalues>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/stopwatch.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

/// Orients `plane` towards the camera: offset >= 0 (the camera centre on the normal's side).
void orientTowardsCamera(Plane& plane) {
  if (plane.offset < 0.0) {
    plane.normal = -plane.normal;
    plane.offset = -plane.offset;
  }
}

/// Residual of one point: the signed point-to-plane distance.
struct PointToPlane {
  explicit PointToPlane(const Eigen::Vector3f& p) : x(p.x()), y(p.y()), z(p.z()) {}
  template <typename T>
  bool operator()(const T* n, const T* d, T* residual) const {
    residual[0] = n[0] * T(x) + n[1] * T(y) + n[2] * T(z) + d[0];
    return true;
  }
  double x, y, z;
};

/// Moments of a point set, for least-squares plane fits without storing the points.
struct Moments {
  double n = 0.0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();

  void add(const Eigen::Vector3d& p, double weight = 1.0) {
    n += weight;
    const double wx = weight * p.x(), wy = weight * p.y(), wz = weight * p.z();
    sum.x() += wx, sum.y() += wy, sum.z() += wz;
    outer(0, 0) += wx * p.x(), outer(0, 1) += wx * p.y(), outer(0, 2) += wx * p.z();
    outer(1, 1) += wy * p.y(), outer(1, 2) += wy * p.z(), outer(2, 2) += wz * p.z();
    outer(1, 0) = outer(0, 1), outer(2, 0) = outer(0, 2), outer(2, 1) = outer(1, 2);
  }
  Moments& operator+=(const Moments& o) {
    n += o.n;
    sum += o.sum;
    outer += o.outer;
    return *this;
  }
};

/// PCA plane of the moments, oriented towards the camera; false when degenerate.
bool planeFromMoments(const Moments& m, Plane& plane) {
  if (m.n < 3.0) return false;
  const Eigen::Vector3d mean = m.sum * (1.0 / m.n);
  Eigen::Matrix3d cov;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) cov(r, c) = m.outer(r, c) / m.n - mean[r] * mean[c];
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  if (eig.info() != Eigen::Success || !(eig.eigenvalues()(1) > 1e-12)) return false;
  plane.normal = eig.eigenvectors().col(0);
  plane.offset = -plane.normal.dot(mean);
  plane.centroid = mean;
  orientTowardsCamera(plane);
  return true;
}

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) / kDegToRad;
}

/// Back-projection factors: x = xs[u] * z, y = ys[v] * z (pinhole, no distortion).
struct Rays {
  std::vector<float> xs, ys;
  explicit Rays(const CameraIntrinsics& k) : xs(k.width), ys(k.height) {
    for (int u = 0; u < k.width; ++u) xs[u] = static_cast<float>((u - k.cx) / k.fx);
    for (int v = 0; v < k.height; ++v) ys[v] = static_cast<float>((v - k.cy) / k.fy);
  }
};

void checkRange(bool ok, const std::string& what) {
  if (!ok) throw PreconditionError("PlaneDetectionOptions: " + what);
}

}  // namespace

Plane Plane::transformed(const RigidTransform& transform) const {
  Plane out = *this;
  out.normal = transform.rotation() * normal;
  // n_c . p_c + d_c = 0 with p_c = R^T (p_w - t): (R n_c) . p_w + d_c - (R n_c) . t = 0.
  out.offset = offset - out.normal.dot(transform.translation());
  out.centroid = transform * centroid;
  return out;
}

void PlaneDetectionOptions::validate() const {
  const auto finitePositive = [](double v) { return std::isfinite(v) && v > 0.0; };
  checkRange(downsample >= 1 && downsample <= 8, "downsample must be 1..8");
  checkRange(finitePositive(normalSmoothing), "normalSmoothing must be > 0 pixels");
  checkRange(finitePositive(angularThresholdDeg) && angularThresholdDeg < 90.0,
             "angularThresholdDeg must be in (0, 90)");
  checkRange(finitePositive(distanceThreshold), "distanceThreshold must be > 0 metres");
  checkRange(minInliers >= 3, "minInliers must be at least 3");
  checkRange(finitePositive(maxCurvature), "maxCurvature must be > 0");
  checkRange(std::isfinite(mergeAngleDeg) && mergeAngleDeg >= 0.0 && mergeAngleDeg < 90.0,
             "mergeAngleDeg must be in [0, 90)");
  checkRange(std::isfinite(mergeDistance) && mergeDistance >= 0.0, "mergeDistance must be >= 0");
  checkRange(loss == RobustLoss::Huber || loss == RobustLoss::Cauchy || loss == RobustLoss::None,
             "unknown loss");
  checkRange(finitePositive(lossScale), "lossScale must be > 0 metres");
  checkRange(refineSamples >= 3, "refineSamples must be at least 3");
  checkRange(finitePositive(labelBase), "labelBase must be > 0 metres");
  checkRange(std::isfinite(labelPerMetre2) && labelPerMetre2 >= 0.0, "labelPerMetre2 must be >= 0");
  checkRange(maxPlanes >= 1, "maxPlanes must be at least 1");
}

Plane fitPlaneLeastSquares(const std::vector<Eigen::Vector3f>& points) {
  Moments m;
  for (const Eigen::Vector3f& p : points) m.add(p.cast<double>());
  Plane plane;
  if (!planeFromMoments(m, plane)) {
    throw InputError("fitPlaneLeastSquares: " + std::to_string(points.size()) +
                     " points do not span a plane");
  }
  plane.inliers = points.size();
  return plane;
}

Plane refinePlane(const std::vector<Eigen::Vector3f>& points, const Plane& initial, RobustLoss loss,
                  double lossScale) {
  if (points.size() < 3) return initial;
  double n[3] = {initial.normal.x(), initial.normal.y(), initial.normal.z()};
  double d = initial.offset;
  ceres::Problem::Options problemOptions;
  problemOptions.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problemOptions);
  std::unique_ptr<ceres::LossFunction> rho;
  if (loss == RobustLoss::Huber) rho = std::make_unique<ceres::HuberLoss>(lossScale);
  if (loss == RobustLoss::Cauchy) rho = std::make_unique<ceres::CauchyLoss>(lossScale);
  for (const Eigen::Vector3f& p : points) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PointToPlane, 1, 3, 1>(new PointToPlane(p)), rho.get(), n,
        &d);
  }
  problem.SetManifold(n, new ceres::SphereManifold<3>());
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 25;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);

  Plane out = initial;
  const Eigen::Vector3d normal(n[0], n[1], n[2]);
  const double len = normal.norm();
  if (!summary.IsSolutionUsable() || !(len > 0.0) || !std::isfinite(d)) return initial;
  out.normal = normal * (1.0 / len);
  out.offset = d / len;
  orientTowardsCamera(out);
  return out;
}

cv::Mat labelPlanes(const cv::Mat& depth, const CameraIntrinsics& k, std::vector<Plane>& planes,
                    const PlaneDetectionOptions& options, std::vector<Plane>* refitted) {
  detail::checkNormalInput(depth, k, "labelPlanes");
  cv::Mat labels(depth.size(), CV_32SC1);  // every pixel is written below
  if (refitted) refitted->assign(planes.begin(), planes.end());
  if (planes.empty()) {
    labels.setTo(-1);
    return labels;
  }
  const Rays rays(k);
  const int count = static_cast<int>(planes.size());
  std::vector<cv::Vec4f> coeffs(count);
  for (int i = 0; i < count; ++i) {
    coeffs[i] = cv::Vec4f(
        static_cast<float>(planes[i].normal.x()), static_cast<float>(planes[i].normal.y()),
        static_cast<float>(planes[i].normal.z()), static_cast<float>(planes[i].offset));
  }
  const float base = static_cast<float>(options.labelBase);
  const float perZ2 = static_cast<float>(options.labelPerMetre2);

  // Row stripes with their own accumulators (cv::parallel_for_ runs stripes concurrently).
  const int stripes = std::min(depth.rows, 16);
  std::vector<std::vector<Moments>> moments(stripes, std::vector<Moments>(count));
  std::vector<std::vector<double>> sq(stripes, std::vector<double>(count, 0.0));
  std::vector<std::vector<std::size_t>> counts(stripes, std::vector<std::size_t>(count, 0));
  const float huber = static_cast<float>(options.lossScale) * 0.5f;
  cv::parallel_for_(cv::Range(0, stripes), [&](const cv::Range& range) {
    // Row buffers: points, the best distance so far and its plane (as a float, exact for plane
    // indices). The plane-outer loop over a row runs on SIMD lanes (one plane per pass instead
    // of a plane loop per pixel).
    using namespace detail::lanes;
    const int w = depth.cols;
    std::vector<float> xs(w), ys(w), zs(w), best(w), index(w);
    for (int s = range.start; s < range.end; ++s) {
      const int v0 = depth.rows * s / stripes, v1 = depth.rows * (s + 1) / stripes;
      for (int v = v0; v < v1; ++v) {
        const float* d = depth.ptr<float>(v);
        int* l = labels.ptr<int>(v);
        forColumns(0, w, [&](auto lane, int u) {
          using T = decltype(lane);
          const T z = load<T>(d + u), zero = splat<T>(0.0f);
          const auto valid = (z > zero) & (z < splat<T>(std::numeric_limits<float>::infinity()));
          const T zv = select(valid, z, zero);
          store(xs.data() + u, load<T>(rays.xs.data() + u) * zv);
          store(ys.data() + u, splat<T>(rays.ys[v]) * zv);
          store(zs.data() + u, zv);
          // -1: never beaten.
          store(best.data() + u,
                select(valid, splat<T>(base) + splat<T>(perZ2) * zv * zv, splat<T>(-1.0f)));
          store(index.data() + u, splat<T>(-1.0f));
        });
        for (int i = 0; i < count; ++i) {
          const cv::Vec4f& c = coeffs[i];
          const float plane = static_cast<float>(i);
          forColumns(0, w, [&](auto lane, int u) {
            using T = decltype(lane);
            const T dist = abs(splat<T>(c[0]) * load<T>(xs.data() + u) +
                               splat<T>(c[1]) * load<T>(ys.data() + u) +
                               splat<T>(c[2]) * load<T>(zs.data() + u) + splat<T>(c[3]));
            const T bestSoFar = load<T>(best.data() + u);
            const auto nearer = dist < bestSoFar;
            store(best.data() + u, select(nearer, dist, bestSoFar));
            store(index.data() + u, select(nearer, splat<T>(plane), load<T>(index.data() + u)));
          });
        }
        for (int u = 0; u < w; ++u) l[u] = static_cast<int>(index[u]);
        // One step of iteratively reweighted least squares with Huber weights: the refit
        // ignores most of what stands on the plane within the band (clutter, bumps). Runs of
        // one plane accumulate in locals (the same additions in the same order).
        for (int u = 0; u < w;) {
          const int plane = l[u];
          if (plane < 0) {
            ++u;
            continue;
          }
          Moments run = moments[s][plane];
          double runSq = sq[s][plane];
          std::size_t runCount = counts[s][plane];
          for (; u < w && l[u] == plane; ++u) {
            const float dist = best[u];
            const double weight = dist <= huber ? 1.0 : huber / dist;
            run.add(Eigen::Vector3d(xs[u], ys[u], zs[u]), weight);
            runCount += 1;
            runSq += static_cast<double>(dist) * dist;
          }
          moments[s][plane] = run;
          sq[s][plane] = runSq;
          counts[s][plane] = runCount;
        }
      }
    }
  });
  for (int i = 0; i < count; ++i) {
    Moments total;
    double sumSq = 0.0;
    std::size_t pixels = 0;
    for (int s = 0; s < stripes; ++s) {
      total += moments[s][i];
      sumSq += sq[s][i];
      pixels += counts[s][i];
    }
    planes[i].inliers = pixels;
    planes[i].centroid =
        total.n > 0 ? Eigen::Vector3d(total.sum * (1.0 / total.n)) : Eigen::Vector3d::Zero();
    planes[i].rmsDistance = pixels > 0 ? std::sqrt(sumSq / static_cast<double>(pixels)) : 0.0;
    if (refitted) {
      Plane fit = planes[i];
      if (planeFromMoments(total, fit)) {
        fit.inliers = planes[i].inliers;
        (*refitted)[i] = fit;
      }
    }
  }
  return labels;
}

cv::Mat planeNormalImage(const cv::Mat& labels, const std::vector<Plane>& planes) {
  requireImage(labels, CV_32SC1, "planeNormalImage", "the labels");
  std::vector<cv::Vec3f> normals(planes.size());
  for (std::size_t i = 0; i < planes.size(); ++i)
    normals[i] = detail::normalPixel(planes[i].normal);
  cv::Mat out(labels.size(), CV_32FC3);
  const int count = static_cast<int>(planes.size());
  for (int v = 0; v < labels.rows; ++v) {
    const int* l = labels.ptr<int>(v);
    cv::Vec3f* o = out.ptr<cv::Vec3f>(v);
    for (int u = 0; u < labels.cols; ++u) {
      o[u] = (l[u] >= 0 && l[u] < count) ? normals[l[u]] : cv::Vec3f(0.0f, 0.0f, 0.0f);
    }
  }
  return out;
}

PlaneDetection detectPlanes(const cv::Mat& depth, const CameraIntrinsics& k,
                            const PlaneDetectionOptions& options) {
  detail::checkNormalInput(depth, k, "detectPlanes");
  options.validate();
  Stopwatch stopwatch;
  const Rays rays(k);

  // Organised cloud of every downsample-th pixel: NaN where the depth is invalid.
  const int step = options.downsample;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->width = static_cast<std::uint32_t>((depth.cols + step - 1) / step);
  cloud->height = static_cast<std::uint32_t>((depth.rows + step - 1) / step);
  cloud->is_dense = false;
  cloud->points.resize(static_cast<std::size_t>(cloud->width) * cloud->height);
  for (std::uint32_t j = 0; j < cloud->height; ++j) {
    const int v = static_cast<int>(j) * step;
    const float* d = depth.ptr<float>(v);
    for (std::uint32_t i = 0; i < cloud->width; ++i) {
      const int u = static_cast<int>(i) * step;
      pcl::PointXYZ& p = (*cloud)(i, j);
      const float z = d[u];
      if (z > 0.0f && std::isfinite(z)) {
        p.x = rays.xs[u] * z;
        p.y = rays.ys[v] * z;
        p.z = z;
      } else {
        p.x = p.y = p.z = kNan;
      }
    }
  }
  pcl::PointCloud<pcl::Normal>::Ptr cloudNormals(new pcl::PointCloud<pcl::Normal>);
  using Estimation = pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal>;
  Estimation ne;
  ne.setNormalEstimationMethod(Estimation::AVERAGE_3D_GRADIENT);
  ne.setMaxDepthChangeFactor(0.02f);
  ne.setNormalSmoothingSize(options.normalSmoothing);
  ne.setDepthDependentSmoothing(true);
  ne.setInputCloud(cloud);
  ne.compute(*cloudNormals);

  const std::size_t subsampledInliers =
      std::max<std::size_t>(3, options.minInliers / static_cast<std::size_t>(step * step));
  pcl::OrganizedMultiPlaneSegmentation<pcl::PointXYZ, pcl::Normal, pcl::Label> segmentation;
  segmentation.setMinInliers(static_cast<unsigned>(subsampledInliers));
  segmentation.setAngularThreshold(options.angularThresholdDeg * kDegToRad);
  segmentation.setDistanceThreshold(options.distanceThreshold);
  segmentation.setMaximumCurvature(options.maxCurvature);
  segmentation.setInputNormals(cloudNormals);
  segmentation.setInputCloud(cloud);
  std::vector<pcl::ModelCoefficients> coefficients;
  std::vector<pcl::PointIndices> inliers;
  segmentation.segment(coefficients, inliers);

  // Regions -> planes (least squares over the region), then merge coplanar regions.
  struct Region {
    Plane plane;
    std::vector<int> indices;
  };
  std::vector<Region> regions;
  for (const pcl::PointIndices& region : inliers) {
    Moments m;
    for (int index : region.indices) {
      const pcl::PointXYZ& p = (*cloud)[index];
      m.add(Eigen::Vector3d(p.x, p.y, p.z));
    }
    Region r;
    if (!planeFromMoments(m, r.plane)) continue;
    r.plane.inliers = region.indices.size();
    r.indices = region.indices;
    regions.push_back(std::move(r));
  }
  std::sort(regions.begin(), regions.end(),
            [](const Region& a, const Region& b) { return a.indices.size() > b.indices.size(); });
  std::vector<Region> merged;
  for (Region& r : regions) {
    bool joined = false;
    for (Region& m : merged) {
      if (angleDeg(m.plane.normal, r.plane.normal) <= options.mergeAngleDeg &&
          std::abs(m.plane.distance(r.plane.centroid)) <= options.mergeDistance &&
          std::abs(r.plane.distance(m.plane.centroid)) <= options.mergeDistance) {
        m.indices.insert(m.indices.end(), r.indices.begin(), r.indices.end());
        joined = true;
        break;
      }
    }
    if (!joined) merged.push_back(std::move(r));
  }
  if (merged.size() > options.maxPlanes) merged.resize(options.maxPlanes);

  PlaneDetection out;
  for (Region& r : merged) {
    // Least squares over the merged region, then the robust refinement on a strided sample.
    Moments m;
    std::vector<Eigen::Vector3f> sample;
    const std::size_t stride = std::max<std::size_t>(
        1, r.indices.size() / static_cast<std::size_t>(options.refineSamples));
    for (std::size_t i = 0; i < r.indices.size(); ++i) {
      const pcl::PointXYZ& p = (*cloud)[r.indices[i]];
      m.add(Eigen::Vector3d(p.x, p.y, p.z));
      if (i % stride == 0) sample.emplace_back(p.x, p.y, p.z);
    }
    Plane plane;
    if (!planeFromMoments(m, plane)) continue;
    if (options.refine) plane = refinePlane(sample, plane, options.loss, options.lossScale);
    plane.inliers = r.indices.size() * static_cast<std::size_t>(step * step);
    out.planes.push_back(plane);
  }
  out.detectMs = stopwatch.lapMs();

  out.labels = labelPlanes(depth, k, out.planes, options);
  // Planes that lost their pixels to a nearer plane are dropped; the rest keep size order.
  std::vector<Plane> kept;
  for (const Plane& plane : out.planes) {
    if (plane.inliers >= options.minInliers / 2) kept.push_back(plane);
  }
  if (kept.size() != out.planes.size()) {
    out.planes = std::move(kept);
    out.labels = labelPlanes(depth, k, out.planes, options);
  }
  std::vector<int> order(out.planes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return out.planes[a].inliers > out.planes[b].inliers; });
  std::vector<Plane> sorted;
  std::vector<int> rank(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    rank[order[i]] = static_cast<int>(i);
    sorted.push_back(out.planes[order[i]]);
  }
  out.planes = std::move(sorted);
  for (int v = 0; v < out.labels.rows; ++v) {
    int* l = out.labels.ptr<int>(v);
    for (int u = 0; u < out.labels.cols; ++u) l[u] = l[u] >= 0 ? rank[l[u]] : l[u];
  }
  for (std::size_t i = 0; i < out.planes.size(); ++i) out.planes[i].id = static_cast<int>(i);
  out.labelMs = stopwatch.elapsedMs();
  return out;
}

}  // namespace geomr
