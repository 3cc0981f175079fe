#pragma once
// Plane tracking across frames (docs/design.md section 4): detected planes are matched to tracks by
// normal angle and offset, their parameters smoothed, and their ids kept, so that plane normals do
// not jitter from frame to frame. With camera poses the tracks live in the world frame: a plane
// found once is carried into later frames (also into frames where detection is skipped or fails).

#include <optional>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/normals/plane_detection.hpp"

namespace geomr {

struct PlaneTrackerOptions {
  PlaneDetectionOptions detection;
  /// Full detection every N frames (1 = every frame); in between, the tracks are predicted into
  /// the frame, its pixels labelled and each plane refitted by least squares on its pixels.
  int detectEvery = 10;
  double matchAngleDeg = 6.0;   ///< a detection matches a track within this angle ...
  double matchDistance = 0.05;  ///< ... and within this offset difference (metres)
  /// Smoothing: each observation enters a running mean weighted by its inlier count, with the
  /// track's accumulated weight capped at `historyFrames` observations of the current size
  /// (a static plane converges; a moving one follows within about that many frames).
  int historyFrames = 30;
  int maxMissedFrames = 30;  ///< a track not seen for longer is dropped

  void validate() const;  ///< throws PreconditionError
};

/// A tracked plane, in the world frame when poses are given, else in the camera frame.
struct PlaneTrack {
  Plane plane;          ///< smoothed; `plane.id` is the track id
  double weight = 0.0;  ///< accumulated observation weight (pixels, capped)
  int lastSeen = -1;    ///< frame number of the last observation
  int observations = 0;
};

/// Tracks planes over a sequence. Not thread-safe; one instance per sequence.
class PlaneTracker {
 public:
  explicit PlaneTracker(const PlaneTrackerOptions& options = {});

  /// Planes of the next frame, in its camera frame, with track ids and per-pixel labels.
  ///
  /// `depth`, `k`: as detectPlanes(). `cameraToWorld`: the frame's pose when known;
  /// without poses the camera is assumed static (or slow) between frames. Mixing frames with and
  /// without poses throws PreconditionError.
  PlaneDetection update(const cv::Mat& depth, const CameraIntrinsics& k,
                        const std::optional<RigidTransform>& cameraToWorld = std::nullopt);

  const std::vector<PlaneTrack>& tracks() const { return mTracks; }
  int frames() const { return mFrame; }
  void reset();

 private:
  /// Fuses the observation (tracking frame) into the best-matching track or starts a new one;
  /// returns the track id.
  int observe(const Plane& observation);
  /// Smooths `observation` (tracking frame) into `track`.
  void fuse(PlaneTrack& track, const Plane& observation) const;

  PlaneTrackerOptions mOptions;
  std::vector<PlaneTrack> mTracks;
  int mFrame = 0;
  int mNextId = 0;
  std::optional<bool> mPosed;
};

}  // namespace geomr
