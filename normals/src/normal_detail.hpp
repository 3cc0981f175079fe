#pragma once
// Private helpers shared by the normal estimators.

#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/normals/normal_blending.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/normals/plane_detection.hpp"

namespace geomr::detail {

/// Throws as estimateNormals() documents for a depth image and intrinsics it cannot use; `who`
/// starts the message.
void checkNormalInput(const cv::Mat& depth, const CameraIntrinsics& k, const char* who);

/// Points of a depth image as planes of x, y and z (CV_32FC1 metres, camera frame; z = 0 where
/// invalid).
struct PointPlanes {
  cv::Mat x, y, z;
};

/// Buffers of estimateNormals() that a caller running it frame after frame keeps, so that they
/// are not allocated (and faulted in) anew per frame.
struct NormalScratch {
  cv::Mat points, sums;  ///< CV_32FC4 points (x, y, z, 1) and their box sums (smoothing > 0)
  PointPlanes planes;    ///< the (smoothed) points the differences are taken of
};

/// estimateNormals() into `normals` (reallocated only when its size or type differs) with the
/// buffers of `scratch`; throws as estimateNormals().
void estimateNormals(const cv::Mat& depth, const CameraIntrinsics& k,
                     const NormalEstimationOptions& options, NormalScratch& scratch,
                     cv::Mat& normals);

/// Row kernels are written once as generic lambdas over a lane type: `float` (one pixel) or
/// `Lanes` (kLanes pixels, OpenCV's universal intrinsics: SSE2, NEON, or plain C++). The helpers
/// below give both the same IEEE single-precision operations, so both paths return the same bits.
namespace lanes {

using Lanes = cv::v_float32x4;
constexpr int kLanes = Lanes::nlanes;

template <typename T>
T splat(float x);
template <>
inline float splat<float>(float x) {
  return x;
}
template <>
inline Lanes splat<Lanes>(float x) {
  return cv::v_setall_f32(x);
}
template <typename T>
T load(const float* p);
template <>
inline float load<float>(const float* p) {
  return *p;
}
template <>
inline Lanes load<Lanes>(const float* p) {
  return cv::v_load(p);
}
inline void store(float* p, float x) { *p = x; }
inline void store(float* p, const Lanes& x) { cv::v_store(p, x); }
/// Interleaved pixels of three channels (CV_32FC3).
inline void store3(float* p, float a, float b, float c) { p[0] = a, p[1] = b, p[2] = c; }
inline void store3(float* p, const Lanes& a, const Lanes& b, const Lanes& c) {
  cv::v_store_interleave(p, a, b, c);
}
inline void load3(const float* p, float& a, float& b, float& c) { a = p[0], b = p[1], c = p[2]; }
inline void load3(const float* p, Lanes& a, Lanes& b, Lanes& c) {
  cv::v_load_deinterleave(p, a, b, c);
}
/// Interleaved pixels of four channels (CV_32FC4).
inline void store4(float* p, float a, float b, float c, float d) {
  p[0] = a, p[1] = b, p[2] = c, p[3] = d;
}
inline void store4(float* p, const Lanes& a, const Lanes& b, const Lanes& c, const Lanes& d) {
  cv::v_store_interleave(p, a, b, c, d);
}
inline void load4(const float* p, float& a, float& b, float& c, float& d) {
  a = p[0], b = p[1], c = p[2], d = p[3];
}
inline void load4(const float* p, Lanes& a, Lanes& b, Lanes& c, Lanes& d) {
  cv::v_load_deinterleave(p, a, b, c, d);
}
/// `mask ? a : b` per lane (masks: bool for float, all-ones lanes for Lanes).
inline float select(bool mask, float a, float b) { return mask ? a : b; }
inline Lanes select(const Lanes& mask, const Lanes& a, const Lanes& b) {
  return cv::v_select(mask, a, b);
}
/// A uniform condition and a per-lane mask.
inline bool both(bool a, bool b) { return a & b; }
inline Lanes both(bool a, const Lanes& b) { return a ? b : cv::v_setzero_f32(); }
/// Whether any lane of the mask is set.
inline bool any(bool mask) { return mask; }
inline bool any(const Lanes& mask) { return cv::v_check_any(mask); }
inline float abs(float x) { return std::abs(x); }
inline Lanes abs(const Lanes& x) { return cv::v_abs(x); }
inline float sqrt(float x) { return std::sqrt(x); }
inline Lanes sqrt(const Lanes& x) { return cv::v_sqrt(x); }

/// Runs `kernel(T{}, u)` over [u0, u1): Lanes for full groups of kLanes, float for the rest.
template <typename Kernel>
void forColumns(int u0, int u1, const Kernel& kernel) {
  int u = u0;
  for (; u + kLanes <= u1; u += kLanes) kernel(Lanes(), u);
  for (; u < u1; ++u) kernel(0.0f, u);
}

}  // namespace lanes

/// The label form of blendNormals() into `out` (reallocated only when its size or type differs);
/// throws as blendNormals().
void blendNormals(const cv::Mat& normals, const cv::Mat& labels, const std::vector<Plane>& planes,
                  const NormalBlendingOptions& options, const cv::Mat& snap, cv::Mat& out);

/// A normal as a pixel of a CV_32FC3 normal image.
inline cv::Vec3f normalPixel(const Eigen::Vector3d& n) {
  return cv::Vec3f(static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()));
}

}  // namespace geomr::detail
