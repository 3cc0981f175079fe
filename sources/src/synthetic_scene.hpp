#pragma once
// The analytic scene behind SyntheticSource: planes, boxes and spheres ray cast into a pinhole
// camera. Private to sources/. Conventions as in geomr/sources/synthetic_source.hpp: metres,
// world up = -Y, cameras in the OpenCV frame, poses camera-to-world.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/sources/synthetic_source.hpp"

namespace geomr::detail {

/// Material of a primitive: an albedo in linear RGB [0, 1], with a checker of `checkerSize`
/// metres (0: plain) that alternates between albedo and albedo * checkerContrast.
struct SyntheticMaterial {
  Eigen::Vector3f albedo{0.7f, 0.7f, 0.7f};
  double checkerSize = 0.0;
  float checkerContrast = 0.6f;
};

/// One rendered view: what a sensor sees and what is exactly there.
struct SyntheticView {
  cv::Mat color;  ///< CV_8UC3 RGB, 8-bit sRGB
  cv::Mat depth;  ///< CV_32FC1 metres with the noise model applied, 0 = missing
  SyntheticGroundTruth truth;
};

/// An analytic scene. Planar surfaces (infinite planes, box faces) carry plane labels 1, 2, ...
/// in the order they are added (a box adds six); spheres are structure (label 0).
class SyntheticScene {
 public:
  /// Infinite plane dot(normal, p) + offset = 0 (world frame). Returns its label.
  int addPlane(const Eigen::Vector3d& normal, double offset, const SyntheticMaterial& material);
  /// Box with centre and half extents (metres), rotated by `yawRadians` about the world up axis.
  /// Returns the label of its first face (faces -X, +X, -Y, +Y, -Z, +Z in the box frame).
  int addBox(const Eigen::Vector3d& centre, const Eigen::Vector3d& halfExtents, double yawRadians,
             const SyntheticMaterial& material);
  void addSphere(const Eigen::Vector3d& centre, double radius, const SyntheticMaterial& material);

  /// The scene described in synthetic_source.hpp.
  static SyntheticScene tableScene();
  /// The world point the table scene's cameras look at (the table top centre).
  static Eigen::Vector3d tableTarget() { return {0.0, -0.75, 0.0}; }

  /// Ray casts the scene from `cameraToWorld` (intrinsics without distortion). The noise of
  /// pixel rows is drawn from generators seeded by (seed, frameIndex, row): deterministic and
  /// independent of the thread count.
  SyntheticView render(const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
                       const KinectNoiseModel& noise, std::uint64_t seed,
                       std::size_t frameIndex) const;

  /// One analytic surface (world frame).
  struct Primitive {
    enum class Kind { Plane, Box, Sphere } kind = Kind::Plane;
    Eigen::Vector3d normal{0, -1, 0};                       ///< Plane, unit
    double offset = 0.0;                                    ///< Plane
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();       ///< Box, Sphere
    Eigen::Vector3d halfExtents = Eigen::Vector3d::Zero();  ///< Box
    double yaw = 0.0;                                       ///< Box, radians about the up axis
    double radius = 0.0;                                    ///< Sphere
    int label = 0;                                          ///< first plane label (0 for spheres)
    SyntheticMaterial material;
  };

 private:
  std::vector<Primitive> mPrimitives;
  int mNextLabel = 1;
};

/// Camera-to-world pose at `eye` looking at `target`, with world up = -Y (image up).
RigidTransform lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target);

}  // namespace geomr::detail
