// geomr track SOURCE --out trajectory.txt [--frames A:B] [--method
// geomr|cv-icp|cv-rgbd|cv-rgbd-icp]
//             [--voxel 0.01] [--stats FILE] [--eval]

#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/core/trajectory.hpp"
#include "geomr/fusion/camera_tracker.hpp"
#include "output_paths.hpp"
#include "progress.hpp"
#include "report_meta.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {
using nlohmann::json;

struct TrackArgs {
  SourceArgs source;
  std::string out;
  std::string frames;
  std::string stats;
  std::string method = "geomr";
  std::string depthFilter = "bilateral";
  double voxel = 0.01;
  std::optional<double> trunc;
  double maxDepth = 4.0;
  std::optional<double> icpDistance, icpAngle, huber;
  bool eval = false;
  int threads = 0;
};

/// Whether t in the trajectory is the source's timestamp (seconds) or the frame number: only
/// TUM lists and OpenNI2 streams record time; folders of numbered frames do not.
TrajectoryTime trajectoryTime(const SourceInfo& info) {
  return info.hasTimestamps ? TrajectoryTime::Seconds : TrajectoryTime::FrameNumber;
}

CameraTrackerOptions trackerOptions(const TrackArgs& args) {
  CameraTrackerOptions o;
  o.method = *parseTrackingMethod(args.method);  // CLI::IsMember checked the name
  o.depthFilter =
      args.depthFilter == "none" ? TrackingDepthFilter::None : TrackingDepthFilter::Bilateral;
  o.volume.voxelSize = args.voxel;
  o.volume.truncation = args.trunc.value_or(4.0 * args.voxel);
  o.volume.maxDepth = args.maxDepth;
  o.maxDepth = args.maxDepth;
  if (args.icpDistance) o.maxPointDistance = *args.icpDistance;
  if (args.icpAngle) o.maxNormalAngleDeg = *args.icpAngle;
  if (args.huber) o.huberDelta = *args.huber;
  validateFlags("--voxel, --trunc, --max-depth, --icp-distance, --icp-angle, --huber",
                [&] { o.validate(); });
  return o;
}

json settingsJson(const CameraTrackerOptions& o) {
  return {{"method", trackingMethodName(o.method)},
          {"voxel_size_m", o.volume.voxelSize},
          {"truncation_m", o.volume.truncation},
          {"depth_range_m", {o.minDepth, o.maxDepth}},
          {"depth_filter", o.depthFilter == TrackingDepthFilter::None ? "none" : "bilateral"},
          {"bilateral",
           {{"diameter_px", o.bilateralDiameter},
            {"sigma_px", o.bilateralSigmaPixels},
            {"sigma_depth_m", o.bilateralSigmaDepth}}},
          {"iterations", o.iterations},
          {"model_width_px", o.modelWidth},
          {"max_point_distance_m", o.maxPointDistance},
          {"max_normal_angle_deg", o.maxNormalAngleDeg},
          {"huber_delta_m", o.huberDelta},
          {"noise_weighting", o.noiseWeighting},
          {"min_inlier_fraction", o.minInlierFraction},
          {"max_residual_rms_m", o.maxResidualRms},
          {"max_translation_jump_m", o.maxTranslationJump},
          {"max_rotation_jump_deg", o.maxRotationJumpDeg}};
}

json errorsJson(const TrajectoryErrors& e) {
  return {{"pairs", e.pairs},
          {"ate_rmse_m", e.ateRmse},
          {"ate_mean_m", e.ateMean},
          {"ate_median_m", e.ateMedian},
          {"ate_max_m", e.ateMax},
          {"rpe_pairs", e.rpePairs},
          {"rpe_translation_rmse_m", e.rpeTranslationRmse},
          {"rpe_translation_mean_m", e.rpeTranslationMean},
          {"rpe_rotation_rmse_deg", e.rpeRotationRmseDeg},
          {"rpe_rotation_mean_deg", e.rpeRotationMeanDeg}};
}

void runTrack(const TrackArgs& args, const GlobalArgs& global) {
  const Stopwatch wall;
  std::optional<tbb::global_control> threadLimit;
  if (args.threads > 0) {
    threadLimit.emplace(tbb::global_control::max_allowed_parallelism,
                        static_cast<std::size_t>(args.threads));
  }
  CameraTracker tracker(trackerOptions(args));
  checkOutputFiles({{"--out", args.out}, {"--stats", args.stats}});  // before any work

  std::unique_ptr<FrameSource> source = args.source.open();
  const SourceInfo& info = source->info();
  if (!info.hasDepth) throw InputError("source '" + args.source.spec + "' has no depth to track");
  if (args.eval && !info.hasPoses) {
    throw InputError("source '" + args.source.spec + "' has no ground-truth poses for --eval");
  }
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);
  checkFrameRange(info, read, args.source.spec);
  const TrajectoryTime time = trajectoryTime(info);

  Progress progress("track", framesToRead(info, read), global.quiet);
  Trajectory estimate, groundTruth;
  json lost = json::array();
  double trackMs = 0.0, integrateMs = 0.0, rayCastMs = 0.0;
  std::size_t done = 0, skipped = 0;
  auto warn = [&](const std::string& what) {
    if (!global.quiet) std::cerr << "warning: " << what << "\n";
  };
  const ReadSummary summary = readFrames(
      *source, read,
      [&](const RgbdFrame& frame) {
        TrackingResult r;
        try {
          r = tracker.track(frame);
        } catch (const FrameError& e) {
          if (!read.skipBadFrames) throw;
          warn(std::string("skipped ") + e.what());
          ++skipped;
          return true;
        }
        const double t = time == TrajectoryTime::Seconds ? frame.timestamp : double(frame.index);
        estimate.push_back({t, r.cameraToWorld});
        if (args.eval && frame.cameraToWorld) groundTruth.push_back({t, *frame.cameraToWorld});
        if (r.lost) {
          lost.push_back(frame.index);
          warn("frame " + std::to_string(frame.index) + " lost: " + r.lostReason);
        }
        trackMs += r.trackMs;
        integrateMs += r.integrateMs;
        rayCastMs += r.rayCastMs;
        progress.update(++done);
        return true;
      },
      [&](const FrameError& e) { warn(std::string("skipped ") + e.what()); });
  progress.finish();
  if (done == 0) throw InputError("no frame of '" + args.source.spec + "' could be tracked");
  writeTumTrajectory(args.out, estimate);

  const double n = static_cast<double>(done);
  json stats = {
      {"source", args.source.spec},
      {"frames", done},
      {"frames_skipped", summary.framesSkipped + skipped},
      {"lost_frames", lost},
      {"t", time == TrajectoryTime::Seconds ? "timestamp" : "frame number"},
      {"settings", settingsJson(tracker.options())},
      {"threads", static_cast<int>(tbb::global_control::active_value(
                      tbb::global_control::max_allowed_parallelism))},
      {"ms_per_frame",
       {{"track", trackMs / n}, {"integrate", integrateMs / n}, {"raycast", rayCastMs / n}}},
  };
  std::optional<TrajectoryErrors> errors;
  if (args.eval) {
    TrajectoryAssociationOptions association;
    association.time = time;
    errors = evaluateTrajectory(estimate, groundTruth, association);
    stats["eval"] = errorsJson(*errors);
  }
  stats["wall_ms"] = wall.elapsedMs();
  addReportMeta(stats);
  if (!args.stats.empty()) writeTextAtomic(args.stats, stats.dump(2) + "\n");
  if (errors) {
    std::ostringstream s;
    s.precision(3);
    s << "ATE RMSE " << errors->ateRmse * 100.0 << " cm, RPE " << errors->rpeTranslationRmse * 100.0
      << " cm / " << errors->rpeRotationRmseDeg << " deg per frame (RMSE, " << errors->pairs
      << " poses)\n";
    std::cout << s.str();
  }
  if (!global.quiet) {
    std::cerr << "track: " << done << " frames (" << lost.size() << " lost), track " << trackMs / n
              << " + integrate " << integrateMs / n << " + ray cast " << rayCastMs / n
              << " ms per frame -> " << args.out << "\n";
  }
}

}  // namespace

void addTrackCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<TrackArgs>();
  CLI::App* cmd = app.add_subcommand(
      "track",
      "Track the depth camera (KinectFusion-style ICP against the fused TSDF, or one of OpenCV's "
      "RGB-D odometries) and write its camera-to-world trajectory in TUM format "
      "(t tx ty tz qx qy qz qw; t the timestamp, or the frame number where the source records "
      "none). The first frame keeps the source's pose when it has one; no later pose is used. "
      "Lost frames keep the last good pose.");
  args->source.addTo(*cmd);
  cmd->add_option("--out", args->out, "Output trajectory (TUM text)")->required();
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->add_option("--method", args->method, "Tracker")
      ->check(CLI::IsMember({"geomr", "cv-icp", "cv-rgbd", "cv-rgbd-icp"}))
      ->capture_default_str();
  cmd->add_option("--voxel", args->voxel, "Voxel size of the fused volume in metres")
      ->capture_default_str()
      ->check(inRange(1e-4, 10.0, "m"));
  cmd->add_option("--trunc", args->trunc,
                  "Truncation distance in metres, 2 to 64 voxels (default: 4 voxels)");
  cmd->add_option("--max-depth", args->maxDepth,
                  "Ignore depth beyond this many metres (more than the minimum depth)")
      ->capture_default_str()
      ->check(inRange(0.1, 1000.0, "m"));
  cmd->add_option("--depth-filter", args->depthFilter, "Depth the tracker aligns")
      ->check(CLI::IsMember({"bilateral", "none"}))
      ->capture_default_str();
  cmd->add_option("--icp-distance", args->icpDistance,
                  "Correspondence distance gate in metres (geomr), > 0");
  cmd->add_option("--icp-angle", args->icpAngle, "Correspondence normal angle gate, degrees")
      ->check(inRange(1e-3, 90.0, "degrees"));
  cmd->add_option("--huber", args->huber, "Huber threshold of the residual in metres (geomr), > 0");
  cmd->add_option("--stats", args->stats,
                  "Write a JSON summary: frames, lost_frames, ms_per_frame, settings, eval");
  cmd->add_flag("--eval", args->eval,
                "Score against the source's poses: ATE RMSE and RPE (TUM benchmark definitions)");
  cmd->add_option("--threads", args->threads, "Worker threads (default: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([args, &global] { runTrack(*args, global); });
}

}  // namespace geomr::cli
