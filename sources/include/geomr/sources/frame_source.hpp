#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "geomr/core/camera.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/core/trajectory.hpp"

namespace geomr {

/// What a source knows before any frame is decoded.
struct SourceInfo {
  std::string format;    ///< "7scenes", "tum", "redwood", "tum-frame", "nyu-frame", "sun-frame",
                         ///< "color-only", "oni", "openni2", "synth"
  std::string location;  ///< the path or URI the source was opened from
  std::optional<std::size_t> frameCount;  ///< unknown for live sensors
  bool hasDepth = true;
  bool hasPoses = false;      ///< the source provides camera-to-world poses
  bool randomAccess = false;  ///< read(index) is supported
  /// Units of the stored depth per metre (1000 for millimetre PNGs, 5000 for TUM). For NYU raw
  /// disparity, which is not linear in depth, this is 0.
  double depthScale = 1000.0;
  CameraIntrinsics color;
  CameraIntrinsics depth;  ///< meaningless when !hasDepth
  RigidTransform depthToColor;
  bool intrinsicsFromFile = false;  ///< false: format defaults or sensor field of view
  /// Frames carry the time the source recorded (TUM lists, `.oni` recordings, sensors) in
  /// RgbdFrame::timestamp; otherwise that is the frame index / 30 and trajectories of the
  /// source are keyed by frame number (core/trajectory.hpp, TrajectoryTime).
  bool hasTimestamps = false;
  /// Frames per second the source records at (the MP4 rate of `geomr render`, `demo` and `live`):
  /// every format GeoMR reads is 30 (Kinect v1 / Xtion, `.oni`, 7-Scenes, TUM, Redwood, synth).
  double frameRate = 30.0;
};

/// Overrides from the command line or the scene file; each replaces what the source reports.
struct SourceOverrides {
  std::optional<CameraIntrinsics> colorIntrinsics;
  std::optional<CameraIntrinsics> depthIntrinsics;
  std::optional<double> depthScale;  ///< units per metre of the stored depth
  std::optional<RigidTransform> depthToColor;
  /// Poses of the frames (the depth camera's camera-to-world, core/trajectory.hpp) replacing the
  /// source's: frame i takes the pose whose t is nearest to its timestamp when the source has
  /// timestamps, else to its frame number, within kTrajectoryMatchTolerance; a frame without
  /// one is a FrameError naming it and `trajectoryName`.
  std::optional<Trajectory> trajectory;
  std::string trajectoryName;  ///< the file the trajectory came from, for messages
};

/// Seconds (or frame numbers) between a frame and the trajectory pose it takes: TUM's
/// associate.py default.
constexpr double kTrajectoryMatchTolerance = 0.02;

/// A stream of RGB-D frames, read one at a time (a folder of 10,000 frames is listed, not loaded).
///
/// `next()` decodes the frame at the cursor and advances it even when the frame is bad, so that a
/// caller may catch FrameError and go on (see readFrames()).
class FrameSource {
 public:
  virtual ~FrameSource() = default;

  const SourceInfo& info() const { return mInfo; }

  /// The next frame, or nullopt at the end. Throws FrameError for a bad frame (cursor advanced)
  /// and InputError when the whole source became unreadable.
  std::optional<RgbdFrame> next();
  /// Frame `index` (0-based). Throws PreconditionError when !info().randomAccess or the index is
  /// out of range; FrameError for a bad frame. Moves the cursor to index + 1.
  RgbdFrame read(std::size_t index);
  /// Sets the cursor; throws PreconditionError without random access (except seek(position())).
  void seek(std::size_t index);
  std::size_t position() const { return mCursor; }

  /// Applied to info() and to every frame read from now on.
  void applyOverrides(const SourceOverrides& overrides);

 protected:
  explicit FrameSource(SourceInfo info) : mInfo(std::move(info)) {}
  /// Decodes frame `index` without intrinsics or overrides (the base class fills those in).
  /// Return nullopt at the end of a stream without a known length.
  virtual std::optional<RgbdFrame> decode(std::size_t index) = 0;
  /// Random-access sources need nothing here; streams move their reader.
  virtual void doSeek(std::size_t index);

  SourceInfo mInfo;

 private:
  void finish(RgbdFrame& frame) const;
  /// The pose of `frame` from mOverrides.trajectory (SourceOverrides::trajectory).
  RigidTransform trajectoryPose(const RgbdFrame& frame) const;

  std::size_t mCursor = 0;
  SourceOverrides mOverrides;
};

/// Opens a source named by one string, detecting its format:
///  - `openni2://` (first device) or `openni2://<uri>`: a live OpenNI2 sensor;
///  - `synth://table[?seed=&frames=&noise=kinect1|none&width=&height=]`: the synthetic table
///    scene (sources/synthetic_source.hpp);
///  - `file.oni`: an OpenNI2 recording (played as fast as it is read, no repeat);
///  - a folder with `rgb.txt` and `depth.txt`: TUM RGB-D (optional `groundtruth.txt`);
///  - a folder with `trajectory.log` or `color/` + `depth/`: Redwood / Open3D;
///  - a folder with `frame-XXXXXX.depth.png`: 7-Scenes / 3DMatch (`camera-intrinsics.txt`);
///  - a folder with `frame-XXXXXX.color.*` and `.pose.txt` but no depth: colour-only with poses;
///  - a folder or file of a single frame named as Open3D's samples are (`TUM_depth.png`,
///    `NYU_depth.pgm`, `SUN_depth.png` beside their colour image).
/// Throws InputError when the path does not exist or its layout is none of these.
std::unique_ptr<FrameSource> openSource(const std::string& spec,
                                        const SourceOverrides& overrides = {});

/// Reads a 3 x 3 camera matrix (whitespace separated, 7-Scenes style) or an Open3D
/// PinholeCameraIntrinsic JSON file. Text files carry no size: pass the image size.
CameraIntrinsics readIntrinsicsFile(const std::string& path, int width = 0, int height = 0);
/// Reads a 4 x 4 homogeneous matrix (whitespace separated) as a rigid transform.
RigidTransform readTransformFile(const std::string& path);

/// Options of readFrames().
struct ReadOptions {
  std::size_t first = 0;            ///< first frame index (0-based)
  std::optional<std::size_t> last;  ///< one past the last frame index (half-open)
  bool skipBadFrames = false;       ///< go on past FrameError instead of rethrowing
};

struct ReadSummary {
  std::size_t framesRead = 0;
  std::size_t framesSkipped = 0;
};

/// Reads frames [first, last) in order and hands each to `visit`; `visit` returns false to stop.
/// With skipBadFrames, a FrameError is passed to `onSkip` (may be empty) and counted.
ReadSummary readFrames(FrameSource& source, const ReadOptions& options,
                       const std::function<bool(const RgbdFrame&)>& visit,
                       const std::function<void(const FrameError&)>& onSkip = {});

}  // namespace geomr
