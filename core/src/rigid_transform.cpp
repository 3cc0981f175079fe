#include "geomr/core/rigid_transform.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"

namespace geomr {

namespace {

/// Largest |t_x|, |t_y|, |t_z| of a pose read by fromMatrix() or fromQuaternion(), metres.
/// 100 km is far beyond any scene GeoMR reconstructs and keeps world coordinates finite and
/// precise to 1 cm once they become floats (float spacing at 1e5 is 0.008); a larger value in a
/// pose file is corrupt data (1e39 passes a finiteness check as a double but is inf as a float).
constexpr double kMaxTranslation = 1e5;

/// Throws InputError naming `what` unless every entry of `t` is within kMaxTranslation.
void checkTranslationRange(const Eigen::Vector3d& t, const std::string& what) {
  if (t.cwiseAbs().maxCoeff() <= kMaxTranslation) return;
  std::ostringstream s;
  s << what << ": translation (" << t.x() << ", " << t.y() << ", " << t.z()
    << ") m out of range (expected |t| <= " << kMaxTranslation << " m per axis)";
  throw InputError(s.str());
}

}  // namespace

RigidTransform::RigidTransform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation)
    : mRotation(rotation), mTranslation(translation) {}

RigidTransform RigidTransform::fromMatrix(const Eigen::Matrix4d& m, const std::string& what,
                                          double tolerance) {
  if (!m.allFinite()) throw InputError(what + ": matrix has non-finite entries");
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > tolerance) {
    throw InputError(what + ": last row is not (0 0 0 1)");
  }
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const double orthoError = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = r.determinant();
  if (orthoError > tolerance || std::abs(det - 1.0) > tolerance) {
    std::ostringstream s;
    s << what << ": not a rigid transform (|R^T R - I| = " << orthoError << ", det R = " << det
      << ", tolerance " << tolerance << ")";
    throw InputError(s.str());
  }
  checkTranslationRange(m.topRightCorner<3, 1>(), what);
  // Re-orthonormalise so that products of many poses stay rigid.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {svd.matrixU() * svd.matrixV().transpose(), m.topRightCorner<3, 1>()};
}

RigidTransform RigidTransform::fromQuaternion(double qx, double qy, double qz, double qw,
                                              const Eigen::Vector3d& t, const std::string& what) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double n = q.norm();
  if (!std::isfinite(n) || n < 1e-12 || !t.allFinite()) {
    throw InputError(what + ": quaternion or translation not finite or zero");
  }
  checkTranslationRange(t, what);
  q.coeffs() /= n;
  return {q.toRotationMatrix(), t};
}

Eigen::Matrix4d RigidTransform::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = mRotation;
  m.topRightCorner<3, 1>() = mTranslation;
  return m;
}

RigidTransform RigidTransform::inverse() const {
  const Eigen::Matrix3d rt = mRotation.transpose();
  return {rt, -(rt * mTranslation)};
}

Eigen::Vector3d RigidTransform::operator*(const Eigen::Vector3d& p) const {
  return mRotation * p + mTranslation;
}

RigidTransform RigidTransform::operator*(const RigidTransform& o) const {
  return {mRotation * o.mRotation, mRotation * o.mTranslation + mTranslation};
}

double RigidTransform::angularDistance(const RigidTransform& a, const RigidTransform& b) {
  return Eigen::AngleAxisd(a.mRotation.transpose() * b.mRotation).angle();
}

double RigidTransform::translationDistance(const RigidTransform& a, const RigidTransform& b) {
  return (a.mTranslation - b.mTranslation).norm();
}

}  // namespace geomr
