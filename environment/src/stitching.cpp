#include "geomr/environment/stitching.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/reconstruction/error.hpp"

namespace geomr {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Bilinear fetch of a CV_32FC3 image at pixel (u, v), border replicated.
inline cv::Vec3f bilinear(const cv::Mat& img, float u, float v) {
  u = std::clamp(u, 0.0f, img.cols - 1.0f);
  v = std::clamp(v, 0.0f, img.rows - 1.0f);
  const int x0 = std::min(static_cast<int>(u), img.cols - 2),
            y0 = std::min(static_cast<int>(v), img.rows - 2);
  const float wx = u - x0, wy = v - y0;
  const cv::Vec3f* r0 = img.ptr<cv::Vec3f>(y0);
  const cv::Vec3f* r1 = img.ptr<cv::Vec3f>(y0 + 1);
  return (1 - wy) * ((1 - wx) * r0[x0] + wx * r0[x0 + 1]) +
         wy * ((1 - wx) * r1[x0] + wx * r1[x0 + 1]);
}

}  // namespace

void StitchingOptions::validate() const {
  if (faceSize <= 0 || !(bias > 0.0f) || !(farPlane > 0.0)) {
    throw PreconditionError("StitchingOptions: faceSize " + std::to_string(faceSize) + ", bias " +
                            std::to_string(bias) + " and farPlane " + std::to_string(farPlane) +
                            " must all be > 0");
  }
}

Stitcher::Stitcher(const StitchingOptions& options) : mOptions(options) {
  mOptions.validate();
  reset();
}

void Stitcher::reset() {
  mColor = Cubemap::create(mOptions.faceSize, CV_32FC3);
  mAlpha = Cubemap::create(mOptions.faceSize, CV_32FC1);
  mFrames = 0;
}

void Stitcher::add(const cv::Mat& input, const CameraIntrinsics& k0, const RigidTransform& pose) {
  if (input.empty() || input.cols != k0.width || input.rows != k0.height ||
      input.type() != CV_32FC3) {
    throw PreconditionError("Stitcher::add: expected a CV_32FC3 image of the intrinsics' size");
  }
  cv::Mat image = input;
  CameraIntrinsics k = k0;
  const int n = mOptions.faceSize;
  if (mOptions.prefilterImage) {
    // Pixels per texel along the optical axis; area-average down to about one.
    const double ratio = (kPi / 2.0 / n) * std::min(k.fx, k.fy);
    if (ratio > 1.5) {
      k = k0.scaled(1.0 / ratio);
      cv::resize(image, image, cv::Size(k.width, k.height), 0, 0, cv::INTER_AREA);
    }
  }

  // Far plane: points P (world) with forward . (P - c) = far, c the camera centre.
  const Eigen::Matrix3d& r = pose.rotation();
  const cv::Matx33f rt(
      static_cast<float>(r(0, 0)), static_cast<float>(r(1, 0)), static_cast<float>(r(2, 0)),
      static_cast<float>(r(0, 1)), static_cast<float>(r(1, 1)), static_cast<float>(r(2, 1)),
      static_cast<float>(r(0, 2)), static_cast<float>(r(1, 2)), static_cast<float>(r(2, 2)));
  const cv::Vec3f forward(static_cast<float>(r(0, 2)), static_cast<float>(r(1, 2)),
                          static_cast<float>(r(2, 2)));
  const Eigen::Vector3d& t = pose.translation();
  const cv::Vec3d pr = mOptions.probePosition;
  const cv::Vec3f probeToCamera(static_cast<float>(t[0] - pr[0]), static_cast<float>(t[1] - pr[1]),
                                static_cast<float>(t[2] - pr[2]));
  const float planeOffset = static_cast<float>(mOptions.farPlane) + forward.dot(probeToCamera);
  const float fx = static_cast<float>(k.fx), fy = static_cast<float>(k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float w = static_cast<float>(k.width), h = static_cast<float>(k.height);
  const float bias = mOptions.bias;

  cv::parallel_for_(cv::Range(0, 6 * n), [&](const cv::Range& range) {
    for (int row = range.start; row < range.end; ++row) {
      const int f = row / n, y = row % n;
      cv::Vec3f* color = mColor.faces[f].ptr<cv::Vec3f>(y);
      float* alpha = mAlpha.faces[f].ptr<float>(y);
      for (int x = 0; x < n; ++x) {
        const cv::Vec3f d = cubeFaceDirection(f, (x + 0.5f) / n, (y + 0.5f) / n);
        const float denom = forward.dot(d);
        if (denom <= 1e-6f) continue;
        const float s = planeOffset / denom;
        if (s <= 0.0f) continue;
        const cv::Vec3f pc = rt * (s * d - probeToCamera);  // the far-plane point, camera frame
        const float u = fx * pc[0] / pc[2] + cx, v = fy * pc[1] / pc[2] + cy;
        const float vx = 2.0f * (u + 0.5f) / w - 1.0f, vy = 2.0f * (v + 0.5f) / h - 1.0f;
        const float a = std::clamp(std::min(1.0f - (vx * vx + vy * vy), 1.0f) * bias, 0.0f, 1.0f);
        if (a <= 0.0f) continue;
        color[x] = a * bilinear(image, u, v) + (1.0f - a) * color[x];
        alpha[x] = a + (1.0f - a) * alpha[x];
      }
    }
  });
  ++mFrames;
}

Cubemap Stitcher::radiance(float minCoverage) const {
  Cubemap out = Cubemap::create(mOptions.faceSize, CV_32FC3);
  for (int f = 0; f < 6; ++f) {
    out.faces[f].forEach<cv::Vec3f>([&](cv::Vec3f& p, const int* pos) {
      const float a = mAlpha.faces[f].at<float>(pos[0], pos[1]);
      p = a > minCoverage ? mColor.faces[f].at<cv::Vec3f>(pos[0], pos[1]) / a : cv::Vec3f(0, 0, 0);
    });
  }
  return out;
}

Cubemap Stitcher::composite(const Cubemap& fill) const {
  fill.validate("Stitcher::composite");
  if (fill.size() != mOptions.faceSize || fill.type() != CV_32FC3) {
    throw PreconditionError(
        "Stitcher::composite: fill must be CV_32FC3 of the stitching face size");
  }
  Cubemap out = Cubemap::create(mOptions.faceSize, CV_32FC3);
  for (int f = 0; f < 6; ++f) {
    out.faces[f].forEach<cv::Vec3f>([&](cv::Vec3f& p, const int* pos) {
      const float a = mAlpha.faces[f].at<float>(pos[0], pos[1]);
      p = mColor.faces[f].at<cv::Vec3f>(pos[0], pos[1]) +
          (1.0f - a) * fill.faces[f].at<cv::Vec3f>(pos[0], pos[1]);
    });
  }
  return out;
}

}  // namespace geomr
