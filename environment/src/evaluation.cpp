#include "geomr/environment/evaluation.hpp"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr {

namespace {
constexpr double kPi = 3.14159265358979323846;
double deg(double d) { return d * kPi / 180.0; }
}  // namespace

const char* toString(CameraPath p) {
  switch (p) {
    case CameraPath::Rotation:
      return "rotation";
    case CameraPath::RotationTranslation:
      return "translation";
    default:
      return "handheld";
  }
}

Eigen::Matrix3d yawPitchRotation(double yaw, double pitch) {
  Eigen::Matrix3d ry, rx;
  ry << std::cos(yaw), 0, std::sin(yaw), 0, 1, 0, -std::sin(yaw), 0, std::cos(yaw);
  rx << 1, 0, 0, 0, std::cos(pitch), -std::sin(pitch), 0, std::sin(pitch), std::cos(pitch);
  return ry * rx;
}

std::vector<RigidTransform> makeCameraPath(CameraPath path, int frames, std::uint32_t seed) {
  if (frames < 1) throw PreconditionError("makeCameraPath: frames < 1");
  std::vector<RigidTransform> poses;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);
  if (path == CameraPath::HandHeld) {
    for (int i = 0; i < frames; ++i) {
      const double a = static_cast<double>(i) / frames;
      const double yaw = 2.0 * kPi * a;
      const double pitch = deg(15.0) * std::sin(4.0 * kPi * a) + deg(2.0) * jitter(rng);
      const Eigen::Vector3d t(0.05 * jitter(rng), 0.05 * jitter(rng), 0.05 * jitter(rng));
      poses.emplace_back(yawPitchRotation(yaw, pitch), t);
    }
    return poses;
  }
  // Rings of yaw at seven pitches (share of frames): 30 degrees apart, so that the part of each
  // view with stitching alpha >= 0.5 (about 80 % of a 45-degree vertical field of view) overlaps.
  const double pitches[7] = {0.0, deg(30), deg(-30), deg(60), deg(-60), deg(85), deg(-85)};
  const double share[7] = {0.22, 0.18, 0.18, 0.13, 0.13, 0.08, 0.08};
  int done = 0;
  for (int ring = 0; ring < 7; ++ring) {
    const int count = ring == 6 ? frames - done
                                : std::max(1, static_cast<int>(std::lround(share[ring] * frames)));
    for (int i = 0; i < count && done < frames; ++i, ++done) {
      const double yaw = 2.0 * kPi * (i + 0.5 * (ring % 2)) / count;
      Eigen::Vector3d t = Eigen::Vector3d::Zero();
      if (path == CameraPath::RotationTranslation) {
        const double s = static_cast<double>(done) / frames;
        // A smooth wander inside a 0.5 m ball.
        t = Eigen::Vector3d(std::sin(2 * kPi * s + 0.3), 0.6 * std::sin(4 * kPi * s),
                            std::cos(6 * kPi * s)) *
            (0.5 / std::sqrt(2.36));
      }
      poses.emplace_back(yawPitchRotation(yaw, pitches[ring]), t);
    }
  }
  return poses;
}

cv::Mat renderCameraView(const cv::Mat& pano, const CameraIntrinsics& k, const RigidTransform& pose,
                         const CameraResponse& camera, double radius, int supersample) {
  requireImage(pano, CV_32FC3, "renderCameraView", "the panorama");
  if (supersample < 1) throw PreconditionError("renderCameraView: supersample < 1");
  // A non-finite ray direction would reach sampleEquirect as a NaN pixel coordinate.
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0.0) || !(k.fy > 0.0) || !std::isfinite(k.fx) ||
      !std::isfinite(k.fy) || !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
    throw PreconditionError(
        "renderCameraView: intrinsics need a positive size, finite focal lengths > 0 and a finite "
        "principal point");
  }
  const bool rotation =
      (pose.rotation().transpose() * pose.rotation() - Eigen::Matrix3d::Identity()).norm() < 1e-3;
  if (!rotation || !pose.translation().allFinite()) {  // a NaN rotation fails the first test
    throw PreconditionError(
        "renderCameraView: the camera pose needs a rotation (R^T R = I within 1e-3) and a finite "
        "translation");
  }
  const Eigen::Matrix3d& r = pose.rotation();
  const Eigen::Vector3d& c = pose.translation();
  if (std::isfinite(radius) && c.norm() >= radius) {
    throw PreconditionError("renderCameraView: camera outside the panorama sphere");
  }
  cv::Mat out(k.height, k.width, CV_8UC3);
  cv::parallel_for_(cv::Range(0, k.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < k.width; ++u) {
        cv::Vec3f sum(0, 0, 0);
        for (int j = 0; j < supersample; ++j) {
          for (int i = 0; i < supersample; ++i) {
            const double pu = u - 0.5 + (i + 0.5) / supersample,
                         pv = v - 0.5 + (j + 0.5) / supersample;
            Eigen::Vector3d d = r * Eigen::Vector3d((pu - k.cx) / k.fx, (pv - k.cy) / k.fy, 1.0);
            d.normalize();
            if (std::isfinite(radius)) {
              // |c + s d| = radius, s > 0.
              const double b = c.dot(d), q = c.squaredNorm() - radius * radius;
              d = c + (-b + std::sqrt(b * b - q)) * d;
            }
            double x, y;
            equirectCoords(d.cast<float>(), pano.cols, pano.rows, x, y);
            sum += sampleEquirect(pano, x, y);
          }
        }
        sum *= 1.0f / (supersample * supersample);
        cv::Vec3b& px = out.at<cv::Vec3b>(v, u);
        for (int ch = 0; ch < 3; ++ch) {
          px[ch] = cv::saturate_cast<uchar>(255.0f * linearToSrgb(camera.toDisplay(sum[ch])));
        }
      }
    }
  });
  return out;
}

float autoExposure(const cv::Mat& pano) {
  double sumW = 0.0, sumLog = 0.0;
  for (int v = 0; v < pano.rows; ++v) {
    const double w = std::cos(kPi / 2.0 - kPi * (v + 0.5) / pano.rows);
    const cv::Vec3f* row = pano.ptr<cv::Vec3f>(v);
    for (int u = 0; u < pano.cols; ++u) {
      sumLog += w * std::log(std::max(static_cast<double>(luminance709(row[u])), 1e-6));
      sumW += w;
    }
  }
  return static_cast<float>(0.18 / std::exp(sumLog / sumW));
}

PanoramaComparison comparePanoramas(const cv::Mat& estimate, const cv::Mat& truth,
                                    const cv::Mat& coverage, const CameraResponse& display,
                                    float minCoverage) {
  requireImage(truth, CV_32FC3, "comparePanoramas", "the true panorama");
  requireImage(estimate, CV_32FC3, truth.size(), "comparePanoramas", "the estimate");
  requireOptionalImage(coverage, CV_32FC1, truth.size(), "comparePanoramas", "the coverage");
  const cv::Mat a = radianceToSrgbFloat(estimate, display);
  const cv::Mat b = radianceToSrgbFloat(truth, display);
  // SSIM map (Wang et al. 2004), constants for a dynamic range of 1.
  const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
  auto blur = [](const cv::Mat& m) {
    cv::Mat o;
    cv::GaussianBlur(m, o, cv::Size(11, 11), 1.5, 1.5, cv::BORDER_REFLECT);
    return o;
  };
  // Per channel: MatExpr adds a scalar to the first channel only of a multi-channel matrix.
  std::vector<cv::Mat> ca, cb, maps(3);
  cv::split(a, ca);
  cv::split(b, cb);
  for (int ch = 0; ch < 3; ++ch) {
    const cv::Mat& x = ca[ch];
    const cv::Mat& y = cb[ch];
    const cv::Mat mu1 = blur(x), mu2 = blur(y);
    const cv::Mat s11 = blur(x.mul(x)) - mu1.mul(mu1), s22 = blur(y.mul(y)) - mu2.mul(mu2),
                  s12 = blur(x.mul(y)) - mu1.mul(mu2);
    const cv::Mat num = (2 * mu1.mul(mu2) + c1).mul(2 * s12 + c2);
    const cv::Mat den = (mu1.mul(mu1) + mu2.mul(mu2) + c1).mul(s11 + s22 + c2);
    cv::divide(num, den, maps[ch]);
  }
  cv::Mat ssimMap;
  cv::merge(maps, ssimMap);

  double wAll = 0, wIn = 0, se = 0, ss = 0;
  for (int v = 0; v < truth.rows; ++v) {
    const double w = std::cos(kPi / 2.0 - kPi * (v + 0.5) / truth.rows);
    for (int u = 0; u < truth.cols; ++u) {
      wAll += w;
      if (!coverage.empty() && coverage.at<float>(v, u) < minCoverage) continue;
      wIn += w;
      const cv::Vec3f d = a.at<cv::Vec3f>(v, u) - b.at<cv::Vec3f>(v, u);
      se += w * d.dot(d) / 3.0;
      const cv::Vec3f s = ssimMap.at<cv::Vec3f>(v, u);
      ss += w * (s[0] + s[1] + s[2]) / 3.0;
    }
  }
  PanoramaComparison c;
  c.coverage = wIn / wAll;
  if (wIn > 0) {
    const double mse = se / wIn;
    c.psnr = mse > 0 ? 10.0 * std::log10(1.0 / mse) : 99.0;
    c.ssim = ss / wIn;
  }
  return c;
}

}  // namespace geomr
