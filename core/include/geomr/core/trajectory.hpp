#pragma once
// Camera trajectories: TUM RGB-D text files and their evaluation (docs/design.md section 5,
// "Tracking").
//
// A trajectory holds the *depth camera's* camera-to-world poses (what the TSDF integrates); the
// colour camera's pose follows through the depth-to-colour extrinsics (core/rgbd_frame.hpp).
// Files are TUM's format (Sturm et al., IROS 2012): one line per pose, `t tx ty tz qx qy qz qw`,
// metres, a unit quaternion in x, y, z, w order; `#` starts a comment line. `t` is either the
// source's timestamp in seconds or the frame number (sources that record no time: 7-Scenes,
// 3DMatch, Redwood, the synthetic scene), see TrajectoryTime.

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// One pose of a trajectory.
struct StampedPose {
  double t = 0.0;                ///< seconds, or the frame number (TrajectoryTime)
  RigidTransform cameraToWorld;  ///< the depth camera's pose, metres
};

/// Poses in strictly increasing t.
using Trajectory = std::vector<StampedPose>;

/// Writes `trajectory` in TUM format, atomically (temporary file beside `path`, then renamed):
/// t with microsecond resolution, translations to 0.1 um, quaternions to 1e-9 with qw >= 0.
/// Throws PreconditionError when t does not strictly increase or is not finite; InputError when
/// the file cannot be written.
void writeTumTrajectory(const std::string& path, const Trajectory& trajectory);

/// Reads a TUM trajectory strictly. Throws InputError "TUM trajectory 'FILE':LINE: ..." for a
/// line that is not 8 numbers, a non-finite value, a quaternion whose norm is not 1 within 1e-3,
/// a translation beyond 1e5 m or a t that does not increase; InputError naming the file when it
/// cannot be read or holds no pose.
Trajectory readTumTrajectory(const std::string& path);

/// What t means, and so how two trajectories' poses are paired.
enum class TrajectoryTime {
  Seconds,      ///< pair the nearest timestamps within a tolerance (TUM's associate.py)
  FrameNumber,  ///< pair equal frame numbers (t rounded to an integer)
};

/// Options of associateTrajectories() and evaluateTrajectory().
struct TrajectoryAssociationOptions {
  TrajectoryTime time = TrajectoryTime::Seconds;
  double maxTimeDifference = 0.02;  ///< seconds, for TrajectoryTime::Seconds; >= 0

  void validate() const;  ///< throws PreconditionError naming the option
};

/// Index pairs (into `a`, into `b`) of poses taken at the same time, in increasing t, each pose
/// used at most once. With Seconds: TUM's associate.py, the closest candidate pairs first among
/// those within maxTimeDifference; with FrameNumber: equal rounded t.
std::vector<std::pair<std::size_t, std::size_t>> associateTrajectories(
    const Trajectory& a, const Trajectory& b, const TrajectoryAssociationOptions& options = {});

/// Errors of an estimated trajectory against ground truth, as the TUM RGB-D benchmark defines
/// them (evaluate_ate.py, evaluate_rpe.py with a fixed delta of one frame).
struct TrajectoryErrors {
  std::size_t pairs = 0;  ///< associated poses
  /// Absolute trajectory error: distances between ground-truth positions and estimated
  /// positions after the rigid alignment (rotation and translation, no scale) of the estimate
  /// that minimises their squared sum (Horn 1987, closed form via Umeyama 1991). Metres.
  double ateRmse = 0.0, ateMean = 0.0, ateMedian = 0.0, ateMax = 0.0;
  /// Maps estimated positions onto the ground truth (ATE's alignment).
  RigidTransform alignment;
  /// Relative pose error per frame: E_i = (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1) over consecutive
  /// associated pairs (Q ground truth, P estimate); its translation length (metres) and its
  /// rotation angle (degrees), RMSE and mean. No alignment is involved.
  std::size_t rpePairs = 0;
  double rpeTranslationRmse = 0.0, rpeTranslationMean = 0.0;
  double rpeRotationRmseDeg = 0.0, rpeRotationMeanDeg = 0.0;
};

/// Associates `estimate` with `groundTruth` and computes ATE and RPE. Throws InputError when
/// fewer than 2 poses are associated (nothing to align or compare); PreconditionError for
/// invalid options.
TrajectoryErrors evaluateTrajectory(const Trajectory& estimate, const Trajectory& groundTruth,
                                    const TrajectoryAssociationOptions& options = {});

}  // namespace geomr
