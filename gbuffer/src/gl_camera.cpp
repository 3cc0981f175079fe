// The OpenCV-camera -> GL-clip conversion (docs/design.md section 1: in exactly one place).

#include "geomr/gbuffer/gl_camera.hpp"

#include <cmath>

namespace geomr {

namespace {

/// GL perspective for window y down the image (see the header), in GL eye coordinates.
Eigen::Matrix4f glPerspective(double fx, double fy, double cx, double cy, int w, int h,
                              const ClipRange& r) {
  const double n = r.nearZ, f = r.farZ;
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = 2.0 * fx / w;
  p(0, 2) = -(2.0 * (cx + 0.5) / w - 1.0);
  p(1, 1) = -2.0 * fy / h;  // window y grows with image rows: down in GL eye space
  p(1, 2) = -(2.0 * (cy + 0.5) / h - 1.0);
  p(2, 2) = -(f + n) / (f - n);
  p(2, 3) = -2.0 * f * n / (f - n);
  p(3, 2) = -1.0;
  return p.cast<float>();
}

/// OpenCV camera frame -> GL eye frame: flip y and z.
Eigen::Matrix4f glEyeFromCamera() { return Eigen::Vector4f(1.0f, -1.0f, -1.0f, 1.0f).asDiagonal(); }

}  // namespace

Eigen::Matrix4f clipFromCamera(const CameraIntrinsics& k, const ClipRange& range) {
  return glPerspective(k.fx, k.fy, k.cx, k.cy, k.width, k.height, range) * glEyeFromCamera();
}

Eigen::Matrix4f clipFromPinhole(int size, float fov, const ClipRange& range) {
  const double f = 0.5 * size / std::tan(0.5 * fov);
  const double c = 0.5 * size - 0.5;
  return glPerspective(f, f, c, c, size, size, range) * glEyeFromCamera();
}

}  // namespace geomr
