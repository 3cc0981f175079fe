#pragma once
// Synthetic RGB-D test bed (docs/design.md sections 4 and 11, `geomr synth`): analytic scenes of
// planes, boxes and spheres ray cast into a pinhole camera, with the Kinect v1 depth noise model of
// Nguyen, Izadi and Lovell 2012, exact normals and plane labels.
//
// Conventions: metres; world frame with up = -Y (docs/design.md section 1); cameras in the OpenCV
// frame (x right, y down, z forward); poses camera-to-world.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// Kinect v1 depth noise (Nguyen et al. 2012 and the Kinect disparity model).
struct KinectNoiseModel {
  bool enabled = true;
  /// Axial: sigma_z(z) = axialBase + axialQuadratic (z - 0.4)^2 metres.
  double axialBase = 0.0012;
  double axialQuadratic = 0.0019;
  double lateralSigmaPx = 0.8;  ///< the ray of a pixel is jittered by this (pixels, Gaussian)
  /// Disparity quantisation: z = f b / d with d quantised to 1/disparitySubpixel pixel.
  double baseline = 0.075;  ///< metres
  double disparitySubpixel = 8.0;
  /// Missing pixels: at grazing incidence the drop probability rises linearly from 0 at
  /// grazingStartDeg to 1 at grazingEndDeg (angle between the surface normal and the ray); at
  /// depth discontinuities a pixel is dropped with probability edgeDropProbability.
  double grazingStartDeg = 70.0;
  double grazingEndDeg = 85.0;
  double edgeDropProbability = 0.5;
  double minRange = 0.4, maxRange = 4.5;  ///< metres; outside, no depth

  /// sigma_z at depth z (metres).
  double axialSigma(double z) const { return axialBase + axialQuadratic * (z - 0.4) * (z - 0.4); }
};

/// Material of a primitive: an albedo in linear RGB [0, 1], with a checker of `checkerSize`
/// metres (0: plain) that alternates between albedo and albedo * checkerContrast.
struct SyntheticMaterial {
  cv::Vec3f albedo{0.7f, 0.7f, 0.7f};
  double checkerSize = 0.0;
  float checkerContrast = 0.6f;
};

/// An analytic scene. Planar surfaces (infinite planes, box faces) carry plane labels 1, 2, ...
/// in the order they are added (a box adds six); spheres are structure (label 0).
class SyntheticScene {
 public:
  /// Infinite plane dot(normal, p) + offset = 0 (world frame, normal unit). Returns its label.
  int addPlane(const cv::Vec3d& normal, double offset, const SyntheticMaterial& material = {});
  /// Box with centre and half extents (metres), rotated by `yawRadians` about the world up axis.
  /// Returns the label of its first face (faces -X, +X, -Y, +Y, -Z, +Z in the box frame).
  int addBox(const cv::Vec3d& centre, const cv::Vec3d& halfExtents, double yawRadians = 0.0,
             const SyntheticMaterial& material = {});
  void addSphere(const cv::Vec3d& centre, double radius, const SyntheticMaterial& material = {});

  /// A room corner with a table, boxes and spheres on it (the default of `geomr synth`): floor
  /// y = 0, walls z = 1.2 and x = -2, a 1.2 x 0.8 m table top at height 0.75 m (y = -0.75)
  /// centred on the origin, two boxes and two spheres on the table and a sunken sphere that
  /// forms a 4 cm bump on the table top.
  static SyntheticScene tableScene();
  /// The world point the table scene's cameras look at (the table top centre).
  static cv::Vec3d tableTarget() { return {0.0, -0.75, 0.0}; }

  int planeLabels() const { return mNextLabel - 1; }

  /// One frame.
  struct Frame {
    RgbdFrame rgbd;       ///< colour CV_8UC3 RGB, noisy depth CV_32FC1 (0 = missing), pose
    cv::Mat cleanDepth;   ///< CV_32FC1 metres, exact (0 where nothing is hit or out of range)
    cv::Mat normals;      ///< CV_32FC3 exact unit normals, camera frame, towards the camera
    cv::Mat planeLabels;  ///< CV_16UC1: planar surface label, 0 on structure or nothing
  };

  /// Ray casts the scene from `cameraToWorld` (intrinsics without distortion). The noise of
  /// pixel rows is drawn from generators seeded by (seed, frameIndex, row): deterministic and
  /// independent of the thread count.
  Frame render(const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
               const KinectNoiseModel& noise, std::uint64_t seed, std::size_t frameIndex) const;

  /// One analytic surface (world frame).
  struct Primitive {
    enum class Kind { Plane, Box, Sphere } kind = Kind::Plane;
    cv::Vec3d normal{0, -1, 0};      ///< Plane
    double offset = 0.0;             ///< Plane
    cv::Vec3d centre{0, 0, 0};       ///< Box, Sphere
    cv::Vec3d halfExtents{0, 0, 0};  ///< Box
    double yaw = 0.0;                ///< Box, radians about the up axis
    double radius = 0.0;             ///< Sphere
    int label = 0;                   ///< first plane label (0 for spheres)
    SyntheticMaterial material;
  };
  const std::vector<Primitive>& primitives() const { return mPrimitives; }

 private:
  std::vector<Primitive> mPrimitives;
  int mNextLabel = 1;
};

/// Camera-to-world pose at `eye` looking at `target`, with world up = -Y (image up).
RigidTransform lookAt(const cv::Vec3d& eye, const cv::Vec3d& target);

/// Options of writeSyntheticSequence() (`geomr synth`).
struct SyntheticSequenceOptions {
  int frames = 30;
  int width = 640, height = 480;
  double focal = 585.0;  ///< pixels (Kinect v1, as 7-Scenes); principal point at the centre
  std::uint64_t seed = 1;
  KinectNoiseModel noise;
  /// Camera path: an arc around the table target at `distance` metres and `cameraHeight` metres
  /// above the floor, sweeping `sweepDeg` degrees over the sequence (0 = static camera).
  double distance = 1.8;
  double cameraHeight = 1.5;
  double sweepDeg = 40.0;

  void validate() const;  ///< throws PreconditionError
};

/// Writes the table scene in the 7-Scenes layout: frame-XXXXXX.color.png, .depth.png (uint16
/// mm), .pose.txt, camera-intrinsics.txt, plus normals_XXXXXX.exr (exact normals, CV_32FC3
/// camera frame, the file's R, G, B = x, y, z) and planes_XXXXXX.png (uint16 plane labels, 0 =
/// none), numbered like the frames.
/// Every file is written atomically. Throws InputError when `folder` cannot be written.
/// `onFrame`, when set, is called with the number of frames written so far (progress).
void writeSyntheticSequence(const std::string& folder, const SyntheticSequenceOptions& options,
                            const std::function<void(int)>& onFrame = {});

/// The exact normals and plane labels `geomr synth` wrote beside frame `index` of `folder`, if
/// any: both empty when the files do not exist. Throws InputError for unreadable files.
struct SyntheticGroundTruth {
  cv::Mat normals;      ///< CV_32FC3 camera frame
  cv::Mat planeLabels;  ///< CV_16UC1
};
SyntheticGroundTruth readSyntheticGroundTruth(const std::string& folder, std::size_t index);

}  // namespace geomr
