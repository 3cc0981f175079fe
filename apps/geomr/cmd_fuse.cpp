// geomr fuse SOURCE --out mesh.ply|.obj|.glb [--voxel 0.01] [--trunc 0.04] [--frames A:B] [--stats
// FILE]

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <exception>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <variant>

#include <tbb/global_control.h>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/fusion/camera_tracker.hpp"
#include "geomr/fusion/tsdf_volume.hpp"
#include "geomr/mesh/mesh_writers.hpp"
#include "output_paths.hpp"
#include "progress.hpp"
#include "report_meta.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {
using nlohmann::json;

struct FuseArgs {
  SourceArgs source;
  std::string out;
  std::string frames;
  std::string stats;
  std::string vdb;
  double voxel = 0.01;
  std::optional<double> trunc;
  double maxDepth = 4.0;
  float maxWeight = 128.0f;
  float minWeight = 0.0f;
  bool condition = false;
  bool noColor = false;
  int threads = 0;
  std::string poses;  ///< "given", "estimate" or empty: estimate when the source has none
};

/// Peak resident set size of this process in bytes (Linux reports kilobytes).
std::size_t peakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<std::size_t>(usage.ru_maxrss) * 1024;
}

/// --out: a mesh format GeoMR writes, chosen by the extension.
const CLI::Validator kMeshOutput(
    [](std::string& path) -> std::string {
      if (meshFileFormatOf(path)) return {};
      return "'" + path + "' has an unknown mesh extension (expected .ply, .obj or .glb)";
    },
    ".ply|.obj|.glb");

bool registered(const RgbdFrame& f) {
  return f.depthToColor.matrix().isIdentity(1e-9) && f.colorIntrinsics == f.depthIntrinsics &&
         f.color.size() == f.depth.size();
}

/// The volume the flags ask for; a usage error naming the flags when one is out of range.
TsdfVolumeOptions volumeOptions(const FuseArgs& args) {
  TsdfVolumeOptions vo;
  vo.voxelSize = args.voxel;
  vo.truncation = args.trunc.value_or(4.0 * args.voxel);
  vo.maxDepth = args.maxDepth;
  vo.maxWeight = args.maxWeight;
  vo.minWeight = args.minWeight;
  vo.color = !args.noColor;
  validateFlags("--voxel, --trunc, --max-depth, --max-weight, --min-weight",
                [&] { vo.validate(); });
  return vo;
}

/// readFrames() on a thread of its own: hands its frames and skipped frames to the caller in
/// order, decoding up to `ahead` frames before the caller asks for them, so that decoding the
/// next frame overlaps the caller's work on this one. The reader runs at the lowest priority
/// (Linux): it fills the time the caller leaves idle and never slows the caller's work down,
/// while a caller waiting for a frame leaves it the CPU. The reader's exception, if any, is
/// rethrown by next() in its place in the sequence; destruction stops the reader.
class FrameReadAhead {
 public:
  /// A frame, or the error of a frame that readFrames() skipped.
  using Item = std::variant<RgbdFrame, FrameError>;

  FrameReadAhead(FrameSource& source, const ReadOptions& read, std::size_t ahead)
      : mAhead(ahead), mThread([this, &source, read] { run(source, read); }) {}
  ~FrameReadAhead() {
    {
      const std::lock_guard<std::mutex> lock(mMutex);
      mCancelled = true;
    }
    mChanged.notify_all();
    mThread.join();
  }
  FrameReadAhead(const FrameReadAhead&) = delete;
  FrameReadAhead& operator=(const FrameReadAhead&) = delete;

  /// The next item; nullopt at the end of the read.
  std::optional<Item> next() {
    std::unique_lock<std::mutex> lock(mMutex);
    ++mWanted;
    mChanged.notify_all();
    mChanged.wait(lock, [&] { return !mItems.empty() || mDone; });
    if (mItems.empty()) {
      if (mError) std::rethrow_exception(mError);
      return std::nullopt;
    }
    Item item = std::move(mItems.front());
    mItems.pop_front();
    return item;
  }
  /// What readFrames() returned; valid once next() returned nullopt.
  const ReadSummary& summary() const { return mSummary; }

 private:
  struct Cancelled {};

  void run(FrameSource& source, const ReadOptions& read) {
#ifdef __linux__
    // Linux gives each thread its own nice value; 19 is the lowest priority.
    setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 19);
#endif
    ReadSummary summary;
    std::exception_ptr error;
    try {
      summary = readFrames(
          source, read, [&](const RgbdFrame& frame) { return push(frame); },
          [&](const FrameError& e) {
            if (!push(e)) throw Cancelled{};
          });
    } catch (const Cancelled&) {
    } catch (...) {
      error = std::current_exception();
    }
    {
      const std::lock_guard<std::mutex> lock(mMutex);
      mSummary = summary;
      mError = error;
      mDone = true;
    }
    mChanged.notify_all();
  }

  /// Queues an item, then waits until the caller wants another one (`ahead` beyond those it
  /// asked for) before the next frame is decoded. False once cancelled.
  bool push(Item item) {
    std::unique_lock<std::mutex> lock(mMutex);
    mItems.push_back(std::move(item));
    ++mPushed;
    mChanged.notify_all();
    mChanged.wait(lock, [&] { return mCancelled || mPushed < mWanted + mAhead; });
    return !mCancelled;
  }

  const std::size_t mAhead;
  std::mutex mMutex;
  std::condition_variable mChanged;
  std::deque<Item> mItems;
  std::size_t mWanted = 0, mPushed = 0;
  bool mDone = false, mCancelled = false;
  ReadSummary mSummary;
  std::exception_ptr mError;
  std::thread mThread;  // last: starts once the members above exist
};

void runFuse(const FuseArgs& args, const GlobalArgs& global) {
  const Stopwatch wall;
  std::optional<tbb::global_control> threadLimit;
  if (args.threads > 0) {
    threadLimit.emplace(tbb::global_control::max_allowed_parallelism,
                        static_cast<std::size_t>(args.threads));
  }
  const TsdfVolumeOptions vo = volumeOptions(args);
  TsdfVolume volume(vo);
  checkOutputFiles(
      {{"--out", args.out}, {"--stats", args.stats}, {"--vdb", args.vdb}});  // before any work

  std::unique_ptr<FrameSource> source = args.source.open();
  const SourceInfo& info = source->info();
  if (!info.hasDepth) throw InputError("source '" + args.source.spec + "' has no depth to fuse");
  // Poses: the source's, or tracked (docs/design.md section 5, "Tracking"): the tracker fuses
  // the raw depth into its own volume, which is then the output unless --condition asks for
  // the conditioned depth, fused at the tracked poses into `volume`.
  const bool estimate = args.poses == "estimate" || (args.poses.empty() && !info.hasPoses);
  if (!estimate && !info.hasPoses) {
    throw InputError("source '" + args.source.spec +
                     "' has no camera poses; use --poses estimate or --trajectory FILE");
  }
  std::optional<CameraTracker> tracker;
  if (estimate) {
    CameraTrackerOptions to;
    to.volume = vo;
    to.maxDepth = vo.maxDepth;
    tracker.emplace(to);
  }
  TsdfVolume& output = tracker && !args.condition ? tracker->volume() : volume;
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);
  checkFrameRange(info, read, args.source.spec);
  const std::optional<std::size_t> total = framesToRead(info, read);

  std::optional<DepthConditioner> conditioner;
  if (args.condition) conditioner.emplace();
  Progress progress("fuse", total, global.quiet);
  double readMs = 0.0, conditionMs = 0.0, integrateMs = 0.0, allocateMs = 0.0, updateMs = 0.0;
  double trackMs = 0.0;
  std::size_t done = 0, blocksTouched = 0;
  json lost = json::array();
  bool warnedColor = false;
  auto fuse = [&](const RgbdFrame& given) {
    RgbdFrame frame = given;  // shallow: the images are shared
    if (tracker) {
      const TrackingResult r = tracker->track(given);
      trackMs += r.trackMs + r.rayCastMs;
      if (r.lost) {
        lost.push_back(given.index);
        if (!global.quiet) {
          std::cerr << "warning: frame " << given.index << " lost: " << r.lostReason << "\n";
        }
        return;
      }
      frame.cameraToWorld = r.cameraToWorld;
      if (!conditioner) {  // the tracker has fused it
        integrateMs += r.integrateMs;
        progress.update(++done);
        return;
      }
    }
    if (!frame.cameraToWorld) {
      throw FrameError(frame.index, "has no camera-to-world pose");
    }
    cv::Mat depth, color;
    CameraIntrinsics k;
    RigidTransform pose;
    if (conditioner) {
      const Stopwatch condition;
      const ConditionedFrame c = conditioner->process(frame);
      conditionMs += condition.elapsedMs();
      depth = c.depth;
      color = c.color;
      k = c.intrinsics;
      pose = *c.cameraToWorld;
    } else {
      // Raw depth in the depth camera's grid, at the depth camera's pose (core/rgbd_frame.hpp).
      depth = frame.depth;
      k = frame.depthIntrinsics;
      pose = *frame.cameraToWorld;
      if (registered(frame)) {
        color = frame.color;
      } else if (!warnedColor && !global.quiet && !args.noColor) {
        std::cerr << "warning: colour is not registered to depth; fusing without colour "
                     "(use --condition to map depth to colour)\n";
        warnedColor = true;
      }
    }
    if (args.noColor) color.release();
    try {
      const IntegrationStats s = volume.integrate(depth, k, pose, color);
      integrateMs += s.totalMs;
      allocateMs += s.allocateMs;
      updateMs += s.updateMs;
      blocksTouched += s.blocks;
    } catch (const FrameError&) {
      throw;
    } catch (const InputError& e) {
      // An empty or unusable frame: a FrameError so that --skip-bad-frames can go on.
      throw FrameError(frame.index, e.what());
    }
    progress.update(++done);
  };
  FrameReadAhead frames(*source, read, 2);
  Stopwatch reading;  // from the end of one frame's work to the next frame's arrival
  while (std::optional<FrameReadAhead::Item> item = frames.next()) {
    if (const auto* frame = std::get_if<RgbdFrame>(&*item)) {
      readMs += reading.elapsedMs();
      fuse(*frame);
    } else if (!global.quiet) {
      std::cerr << "warning: skipped " << std::get<FrameError>(*item).what() << "\n";
    }
    reading.restart();
  }
  const ReadSummary& summary = frames.summary();
  progress.finish();
  if (done == 0) throw InputError("no frame of '" + args.source.spec + "' could be fused");

  const TsdfMemoryStats memory = output.memoryStats();
  Stopwatch stage;
  Mesh mesh = output.extractMesh();
  computeVertexNormals(mesh);  // area-weighted
  const double meshMs = stage.lapMs();
  writeMesh(args.out, mesh, "GeoMR TSDF mesh, metres, world frame");
  const double writeMs = stage.lapMs();
  if (!args.vdb.empty()) output.writeVdb(args.vdb);

  const double n = static_cast<double>(done);
  const double wallMs = wall.elapsedMs();
  json stats = {
      {"source", args.source.spec},
      {"frames", done},
      {"frames_skipped", summary.framesSkipped},
      {"depth", conditioner ? "conditioned" : "raw"},
      {"poses", estimate ? "estimate" : "given"},
      {"lost_frames", lost},
      {"voxel_size_m", vo.voxelSize},
      {"truncation_m", vo.truncation},
      {"max_depth_m", vo.maxDepth},
      {"max_weight", vo.maxWeight},
      {"min_weight", vo.minWeight},
      {"color", vo.color},
      {"threads", static_cast<int>(tbb::global_control::active_value(
                      tbb::global_control::max_allowed_parallelism))},
      {"ms_per_frame",
       {{"read", readMs / n},
        {"condition", conditionMs / n},
        {"track", trackMs / n},
        {"integrate", integrateMs / n},
        {"integrate_allocate", allocateMs / n},
        {"integrate_update", updateMs / n}}},
      {"blocks_touched_per_frame", static_cast<double>(blocksTouched) / n},
      {"mesh",
       {{"path", args.out},
        {"vertices", mesh.positions.size()},
        {"triangles", mesh.triangleCount()},
        {"extract_ms", meshMs},
        {"write_ms", writeMs}}},
      {"memory",
       {{"blocks", memory.blocks},
        {"active_voxels", memory.activeVoxels},
        {"grid_bytes", memory.bytes},
        {"peak_rss_bytes", peakRssBytes()}}},
      {"wall_ms", wallMs},
  };
  addReportMeta(stats);
  if (!args.stats.empty()) writeTextAtomic(args.stats, stats.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "fuse: " << done << " frames, integrate " << integrateMs / n << " ms per frame, "
              << memory.activeVoxels << " voxels in " << memory.blocks << " blocks ("
              << memory.bytes / (1024.0 * 1024.0) << " MiB), mesh " << mesh.triangleCount()
              << " triangles in " << meshMs << " ms -> " << args.out << "\n";
  }
}

}  // namespace

void addFuseCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<FuseArgs>();
  CLI::App* cmd = app.add_subcommand(
      "fuse",
      "Fuse posed depth frames into a sparse TSDF (OpenVDB) and write its marching-cubes mesh "
      "with vertex colours and normals, in the format of --out's extension: .ply (binary), .obj or "
      ".glb (glTF 2.0). Uses the raw depth in the depth camera's grid by "
      "default (right for registered datasets such as 7-Scenes); --condition runs the depth "
      "conditioner (map to colour, crop, fill, smooth) first. Poses are the source's, or estimated "
      "by tracking (--poses estimate, the default for sources without poses).");
  args->source.addTo(*cmd);
  cmd->add_option("--out", args->out, "Output mesh: .ply, .obj or .glb")
      ->required()
      ->check(kMeshOutput);
  cmd->add_option("--voxel", args->voxel, "Voxel size in metres")
      ->capture_default_str()
      ->check(inRange(1e-4, 10.0, "m"));
  cmd->add_option("--trunc", args->trunc,
                  "Truncation distance in metres, 2 to 64 voxels (default: 4 voxels)");
  cmd->add_option("--max-depth", args->maxDepth,
                  "Ignore depth beyond this many metres (more than the 0.1 m minimum depth)")
      ->capture_default_str()
      ->check(inRange(0.1, 1000.0, "m"));
  cmd->add_option("--max-weight", args->maxWeight, "Cap of the per-voxel weight (frames), > 0")
      ->capture_default_str();
  cmd->add_option("--min-weight", args->minWeight,
                  "Mesh only voxels seen at least this often (weight), 0 to --max-weight")
      ->capture_default_str();
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->add_option("--stats", args->stats,
                  "Write a JSON summary: timings per frame, memory, mesh size");
  cmd->add_option("--vdb", args->vdb, "Also write the tsdf, weight and color grids (.vdb)");
  cmd->add_flag("--condition", args->condition,
                "Condition depth first (DepthConditioner defaults) and fuse in the colour grid");
  cmd->add_flag("--no-color", args->noColor, "Keep no colour in the volume or the mesh");
  cmd->add_option("--poses", args->poses,
                  "given (the source's, or --trajectory's) or estimate (camera tracking, "
                  "docs/design.md section 5; world frame: the first frame's pose); default: "
                  "given when the source has poses, else estimate")
      ->check(CLI::IsMember({"given", "estimate"}));
  cmd->add_option("--threads", args->threads, "Worker threads (default: all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([args, &global] { runFuse(*args, global); });
}

}  // namespace geomr::cli
