#pragma once
// Synthetic RGB-D source (docs/design.md sections 4 and 11, `synth://table`, `geomr synth`): a
// room corner with a table, boxes and spheres, ray cast into a pinhole camera that orbits the
// table, with the Kinect v1 depth noise model of Nguyen, Izadi and Lovell 2012. Its ground truth
// (exact depth, normals, plane labels) comes from SyntheticSource's accessors; the poses are
// those of the frames.
//
// The scene, world frame in metres with up = -Y (docs/design.md section 1): floor y = 0, back
// wall z = 1.2, side wall x = -2, a 1.2 x 0.8 m table top at height 0.75 m (its top face is the
// plane y = -0.75) centred on the x and z axes, two boxes and two spheres on it, and a sphere sunk
// into the table top that forms a 4 cm bump at (0, -0.75, -0.05). Cameras are in the OpenCV frame
// (x right, y down, z forward); poses are camera-to-world.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/sources/frame_source.hpp"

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
  /// Metres; outside, no depth. Applies without noise (enabled = false) too.
  double minRange = 0.4, maxRange = 4.5;

  /// sigma_z at depth z (metres).
  double axialSigma(double z) const { return axialBase + axialQuadratic * (z - 0.4) * (z - 0.4); }
};

/// What SyntheticSource renders. The keys of `synth://table?...` set `seed`, `frames`, `width`,
/// `height` and `noise.enabled`; the rest keep these defaults there.
struct SyntheticSourceOptions {
  int frames = 30;
  int width = 640, height = 480;  ///< pixels, 16..4096
  double focal = 585.0;    ///< pixels (Kinect v1, as 7-Scenes); principal point at the centre
  std::uint64_t seed = 1;  ///< of the noise
  KinectNoiseModel noise;
  /// Camera path: an arc around the table top centre (0, -0.75, 0) at `distance` metres and
  /// `cameraHeight` metres above the floor, in front of the back wall (cameras at negative z
  /// looking towards +z), sweeping `sweepDeg` degrees symmetrically about the -Z axis over the
  /// frames (0, or a single frame: a static camera at x = 0).
  double distance = 1.8;
  double cameraHeight = 1.5;
  double sweepDeg = 40.0;
  /// A depth camera apart from the colour camera, for calibration tests: depth (and the ground
  /// truth) is rendered by the posed camera with focal length depthFocalScale * focal (principal
  /// point at the centre); colour by a camera with `focal` at pose * depthToColor^-1. The frames
  /// still claim to be registered (depth intrinsics = colour's, depthToColor identity), as datasets
  /// published "registered" that are not; these two fields are the truth. Defaults: one camera.
  double depthFocalScale = 1.0;  ///< 0.5..2
  RigidTransform depthToColor;   ///< depth-camera points to colour-camera points, metres

  void validate() const;  ///< throws PreconditionError naming the field
};

/// Reads `synth://table[?key=value&...]` (keys `seed`, `frames`, `noise=kinect1|none`, `width`,
/// `height`, each optional, each at most once). Setting `width` keeps the default field of view:
/// the focal length becomes 585 * width / 640 pixels. Throws InputError naming the key and what
/// was expected for an unknown scene or key, a malformed or out-of-range value.
SyntheticSourceOptions parseSyntheticSpec(const std::string& spec);

/// The exact surface under each pixel of one synthetic frame.
struct SyntheticGroundTruth {
  /// CV_32FC1 metres along the optical axis, exact; 0 where nothing is hit. Not stored by
  /// writeSyntheticSequence(), so empty when read back by readSyntheticGroundTruth().
  cv::Mat depth;
  cv::Mat normals;      ///< CV_32FC3 exact unit normals, camera frame, towards the camera
  cv::Mat planeLabels;  ///< CV_16UC1 planar surface label (1, 2, ...), 0 on structure or nothing
};

/// The table scene as a frame source (format "synth"), deterministic per seed and random
/// access: frame i depends only on the options and i. Colour CV_8UC3 RGB (Lambertian shading
/// under one directional light, 8-bit sRGB); depth CV_32FC1 metres with the Kinect v1 noise (0 =
/// missing); camera-to-world poses. As for every source, reading frames is not thread safe;
/// pose() and groundTruth() are.
class SyntheticSource final : public FrameSource {
 public:
  /// Throws PreconditionError when `options` are invalid.
  explicit SyntheticSource(const SyntheticSourceOptions& options,
                           std::string location = "synth://table");
  ~SyntheticSource() override;

  const SyntheticSourceOptions& options() const { return mOptions; }
  /// Camera-to-world pose of frame `index`. Throws PreconditionError when out of range.
  RigidTransform pose(std::size_t index) const;
  /// Exact depth, normals and plane labels of frame `index`, in the camera of its frame (the
  /// last frame read is cached, so this costs nothing after reading it). Throws
  /// PreconditionError when `index` is out of range.
  SyntheticGroundTruth groundTruth(std::size_t index) const;

 protected:
  std::optional<RgbdFrame> decode(std::size_t index) override;

 private:
  SyntheticSourceOptions mOptions;
  struct Impl;  ///< the scene and the cache of the last rendered frame
  std::unique_ptr<Impl> mImpl;
};

/// Writes every frame of `source` in the 7-Scenes layout: frame-XXXXXX.color.png, .depth.png
/// (uint16 mm), .pose.txt, camera-intrinsics.txt, plus normals_XXXXXX.exr (exact normals,
/// CV_32FC3 camera frame, the file's R, G, B = x, y, z) and planes_XXXXXX.png (uint16 plane labels,
/// 0 = none), numbered like the frames (`geomr synth`). Every file is written atomically. Throws
/// InputError when `folder` cannot be written. `onFrame`, when set, is called with the number of
/// frames written so far (progress).
void writeSyntheticSequence(SyntheticSource& source, const std::string& folder,
                            const std::function<void(std::size_t)>& onFrame = {});

/// The exact normals and plane labels writeSyntheticSequence() wrote beside frame `index` of
/// `folder`, or nullopt when the files do not exist (depth stays empty). Throws InputError for
/// unreadable files.
std::optional<SyntheticGroundTruth> readSyntheticGroundTruth(const std::string& folder,
                                                             std::size_t index);

}  // namespace geomr
