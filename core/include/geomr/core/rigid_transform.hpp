#pragma once

#include <string>

#include <Eigen/Core>

namespace geomr {

/// A rotation followed by a translation: p' = R p + t, metres.
///
/// Poses in GeoMR are camera-to-world (they map camera-frame points into the world frame), as in
/// 7-Scenes, 3DMatch and TUM ground truth. Extrinsics are named source-to-target
/// (depthToColor maps depth-camera points into the colour camera frame).
class RigidTransform {
 public:
  RigidTransform() = default;  ///< identity
  RigidTransform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);

  static RigidTransform identity() { return {}; }
  /// From a homogeneous 4 x 4 matrix. Throws InputError naming `what` unless the matrix is finite,
  /// every translation entry is within +-1e5 m (so that it stays finite and precise to 1 cm as a
  /// float), its last row is (0 0 0 1) and its upper 3 x 3 block is a rotation
  /// within `tolerance`
  /// (|R^T R - I| and |det R - 1|; dataset poses are orthonormal to about 1e-4 only). The
  /// rotation is re-orthonormalised (nearest rotation by SVD).
  static RigidTransform fromMatrix(const Eigen::Matrix4d& matrix, const std::string& what,
                                   double tolerance = 1e-2);
  /// From a unit quaternion (x, y, z, w order as in TUM files) and a translation. The quaternion
  /// is normalised; throws InputError naming `what` if it is not finite or has zero norm, or a
  /// translation entry is beyond +-1e5 m.
  static RigidTransform fromQuaternion(double qx, double qy, double qz, double qw,
                                       const Eigen::Vector3d& translation, const std::string& what);

  const Eigen::Matrix3d& rotation() const { return mRotation; }
  const Eigen::Vector3d& translation() const { return mTranslation; }
  Eigen::Matrix4d matrix() const;

  RigidTransform inverse() const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const;
  RigidTransform operator*(const RigidTransform& other) const;

  /// Rotation angle (radians) and translation distance (metres) between two transforms.
  static double angularDistance(const RigidTransform& a, const RigidTransform& b);
  static double translationDistance(const RigidTransform& a, const RigidTransform& b);

 private:
  Eigen::Matrix3d mRotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d mTranslation = Eigen::Vector3d::Zero();
};

}  // namespace geomr
