#include "geomr/normals/normal_baselines.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <pcl/features/integral_image_normal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <opencv2/core.hpp>
#include <opencv2/rgbd/depth.hpp>

#include "geomr/core/error.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace {

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

/// Normalises n, orients it towards the camera (dot(n, p) < 0) and writes zeros for NaN or
/// degenerate normals.
inline cv::Vec3f convention(float nx, float ny, float nz, float px, float py, float pz) {
  const float len2 = nx * nx + ny * ny + nz * nz;
  if (!std::isfinite(len2) || !(len2 > 0.0f) || !std::isfinite(px + py + pz)) {
    return cv::Vec3f(0.0f, 0.0f, 0.0f);
  }
  float s = 1.0f / std::sqrt(len2);
  if (nx * px + ny * py + nz * pz > 0.0f) s = -s;
  return cv::Vec3f(nx * s, ny * s, nz * s);
}

cv::Mat pclNormals(const cv::Mat& depth, const CameraIntrinsics& k, bool covariance,
                   int windowSize) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->width = static_cast<std::uint32_t>(depth.cols);
  cloud->height = static_cast<std::uint32_t>(depth.rows);
  cloud->is_dense = false;
  cloud->points.resize(static_cast<std::size_t>(depth.total()));
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const float y = static_cast<float>((v - k.cy) / k.fy);
    for (int u = 0; u < depth.cols; ++u) {
      pcl::PointXYZ& p = (*cloud)(u, v);
      const float z = d[u];
      if (z > 0.0f && std::isfinite(z)) {
        p.x = static_cast<float>((u - k.cx) / k.fx) * z;
        p.y = y * z;
        p.z = z;
      } else {
        p.x = p.y = p.z = kNan;
      }
    }
  }
  using Estimation = pcl::IntegralImageNormalEstimation<pcl::PointXYZ, pcl::Normal>;
  Estimation ne;
  ne.setNormalEstimationMethod(covariance ? Estimation::COVARIANCE_MATRIX
                                          : Estimation::AVERAGE_3D_GRADIENT);
  ne.setMaxDepthChangeFactor(0.02f);
  ne.setNormalSmoothingSize(static_cast<float>(windowSize));
  ne.setDepthDependentSmoothing(true);
  ne.setViewPoint(0.0f, 0.0f, 0.0f);
  ne.setInputCloud(cloud);
  pcl::PointCloud<pcl::Normal> out;
  ne.compute(out);
  cv::Mat normals(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v) {
    cv::Vec3f* o = normals.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const pcl::Normal& n = out(u, v);
      const pcl::PointXYZ& p = (*cloud)(u, v);
      o[u] = convention(n.normal_x, n.normal_y, n.normal_z, p.x, p.y, p.z);
    }
  }
  return normals;
}

cv::Mat openCvNormals(const cv::Mat& depth, const CameraIntrinsics& k, bool fals, int windowSize) {
  // depthTo3d takes float depth in metres; invalid pixels must be NaN (0 would be a point at
  // the optical centre).
  cv::Mat d = depth.clone();
  d.setTo(kNan, ~(depth > 0.0f));
  const cv::Mat kMat = cv::Mat(k.matrix());
  cv::Mat k32;
  kMat.convertTo(k32, CV_32F);
  cv::Mat points;
  cv::rgbd::depthTo3d(d, k32, points);
  const cv::Ptr<cv::rgbd::RgbdNormals> computer =
      cv::rgbd::RgbdNormals::create(depth.rows, depth.cols, CV_32F, k32, windowSize,
                                    fals ? cv::rgbd::RgbdNormals::RGBD_NORMALS_METHOD_FALS
                                         : cv::rgbd::RgbdNormals::RGBD_NORMALS_METHOD_SRI);
  cv::Mat raw;
  (*computer)(points, raw);
  cv::Mat normals(depth.size(), CV_32FC3);
  for (int v = 0; v < depth.rows; ++v) {
    const cv::Vec3f* r = raw.ptr<cv::Vec3f>(v);
    const cv::Vec3f* p = points.ptr<cv::Vec3f>(v);
    cv::Vec3f* o = normals.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      o[u] = depth.at<float>(v, u) > 0.0f
                 ? convention(r[u][0], r[u][1], r[u][2], p[u][0], p[u][1], p[u][2])
                 : cv::Vec3f(0.0f, 0.0f, 0.0f);
    }
  }
  return normals;
}

}  // namespace

cv::Mat estimateNormalsBaseline(const cv::Mat& depth, const CameraIntrinsics& k,
                                BaselineNormalMethod method, int windowSize) {
  detail::checkNormalInput(depth, k, "estimateNormalsBaseline");
  if (windowSize != 1 && windowSize != 3 && windowSize != 5 && windowSize != 7) {
    throw PreconditionError("estimateNormalsBaseline: window size " + std::to_string(windowSize) +
                            " (expected 1, 3, 5 or 7 pixels)");
  }
  switch (method) {
    case BaselineNormalMethod::PclCovariance:
      return pclNormals(depth, k, true, windowSize);
    case BaselineNormalMethod::PclAverage3DGradient:
      return pclNormals(depth, k, false, windowSize);
    case BaselineNormalMethod::OpenCvFals:
      return openCvNormals(depth, k, true, windowSize);
    case BaselineNormalMethod::OpenCvSri:
      return openCvNormals(depth, k, false, windowSize);
  }
  throw PreconditionError("estimateNormalsBaseline: unknown method");
}

}  // namespace geomr
