// geomr live SOURCE [--scene FILE] [--out DIR] [--frames-out] [--format png|exr] [--no-window]
//                   [--no-render] [--realtime] [--render-scale S] [--frames A:B]
//                   [--poses given|estimate] [--response R] [--skip-bad-frames]
//
// Streams a sensor or a recording through the whole library pipeline with a measured frame
// budget (docs/design.md section 12). A thin caller of geomr::MixedRealityPipeline and of the
// capture thread of live_loop.hpp. The window (issue 15 item 2) is not built yet: --no-window is
// required.

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "live_loop.hpp"
#include "progress.hpp"
#include "render_run.hpp"
#include "report_meta.hpp"
#include "scene_file.hpp"
#include "usage.hpp"
#include "video_output.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

struct LiveArgs {
  SourceArgs source;
  std::string scene;
  std::string out;
  bool framesOut = false;
  ImageFormat format = ImageFormat::Png;  ///< of --frames-out
  bool noWindow = false;
  bool noRender = false;
  bool realtime = false;
  double renderScale = 1.0;
  std::string frames;
  std::string poses;  ///< "given", "estimate" or empty: estimate when the source has no poses
  ResponseArgs response;
  int debugStageDelayMs = 0;
};

/// DIR/live.mp4 (the composites at the source's rate, SourceInfo::frameRate, written under its
/// partial name until the session ends) and, with --frames-out, DIR/frame_i.png (or .exr).
class LiveFiles {
 public:
  LiveFiles(const LiveArgs& args, double fps)
      : mOut(args.out),
        mFramesOut(args.framesOut),
        mFormat(args.format),
        mVideo((mOut / "live.mp4").string(), fps) {
    fs::create_directories(mOut);
  }

  /// The composite of source frame `index`. Source frames that were dropped or skipped since the
  /// last composite repeat the previous one, as a display would have kept showing it.
  void write(std::size_t index, const RenderOutput& r) {
    if (mFramesOut) writeFrameImage(mOut.string(), index, r, mFormat);
    const std::size_t repeats = mLastIndex && index > *mLastIndex ? index - *mLastIndex - 1 : 0;
    if (repeats > 0) mVideo.write(mLast, repeats);
    mVideo.write(r.image);
    r.image.copyTo(mLast);
    mLastIndex = index;
  }

  /// Closes the video and gives it its name; nothing when no composite was written.
  void finish() { mVideo.finish(); }

  const std::string& videoPath() const { return mVideo.path(); }
  bool hasVideo() const { return mLastIndex.has_value(); }
  fs::path statsPath() const { return mOut / "stats.json"; }

 private:
  fs::path mOut;
  bool mFramesOut;
  ImageFormat mFormat;
  Mp4Writer mVideo;
  cv::Mat mLast;
  std::optional<std::size_t> mLastIndex;
};

/// The scene file of --scene (an empty scene with default options without it).
SceneFile sceneOf(const LiveArgs& args) {
  SceneFile file;
  if (!args.scene.empty()) file = readSceneFile(args.scene);
  return file;
}

ReadOptions frameRange(const SceneFile& file, const LiveArgs& args) {
  ReadOptions read = sceneFrameRange(file, args.frames);
  read.skipBadFrames = args.source.skipBadFrames;
  return read;
}

MixedRealityPipelineOptions pipelineOptions(const SceneFile& file, const LiveArgs& args,
                                            const SourceInfo& info) {
  MixedRealityPipelineOptions o = file.options;
  if (args.noRender) o.stages.render = false;
  o.renderScale = args.renderScale;
  o.render.camera = args.response.applyTo(o.render.camera);
  if (args.framesOut && args.format == ImageFormat::Exr) o.aovs = true;  // the HDR read back
  applyPoses(o, args.poses.empty() ? file.poses : args.poses, info, args.source.spec);
  return o;
}

/// The every-N rates of the stages that ran, for stats.json.
json stageRates(const MixedRealityPipelineOptions& o, const MixedRealityScene& scene) {
  json rates = json::object();
  if (o.stages.lightEstimation && !scene.estimatedLights.empty()) {
    rates["light_estimation_every"] = o.lightEstimationEvery;
  }
  if (o.estimatedEnvironment) {
    rates["environment_refilter_every"] = o.estimatedEnvironment->refilterEvery;
  }
  return rates;
}

const char* signalName(int signal) { return signal == SIGINT ? "SIGINT" : "SIGTERM"; }

/// What ended a session.
struct LiveEnd {
  int signal = 0;            ///< SIGINT or SIGTERM, 0: the source ended
  std::exception_ptr error;  ///< a frame that stopped the session, rethrown after
};

/// The processing loop: takes frames from the capture until it ends, a signal arrives or a
/// frame fails; every composite goes to `files`.
class LiveSession {
 public:
  LiveSession(const LiveArgs& args, const GlobalArgs& global, MixedRealityPipeline& pipeline,
              std::optional<LiveFiles>& files)
      : mArgs(args), mGlobal(global), mPipeline(pipeline), mFiles(files) {}

  LiveEnd run(CaptureThread& capture, const StopSignals& signals, Progress& progress) {
    LiveEnd end;
    try {
      for (end.signal = signals.received(); end.signal == 0; end.signal = signals.received()) {
        std::optional<CapturedFrame> f = capture.mailbox().take(std::chrono::milliseconds(50));
        if (!f) {
          if (capture.mailbox().finished()) break;
          continue;
        }
        if (process(*f)) {
          progress.setDetail(mStats.progressText());
          progress.update(mStats.frames());
        }
      }
    } catch (...) {
      end.error = std::current_exception();
    }
    capture.stop();
    return end;
  }

  const LiveStats& stats() const { return mStats; }
  std::size_t skipped() const { return mSkipped; }
  std::size_t lost() const { return mLost; }

 private:
  /// False when the frame was skipped.
  bool process(const CapturedFrame& f) {
    if (mArgs.debugStageDelayMs > 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(mArgs.debugStageDelayMs));
    }
    std::optional<FrameResult> r;
    try {
      r = mPipeline.process(f.frame);
    } catch (const FrameError& e) {
      if (!mArgs.source.skipBadFrames) throw;
      warn(std::string("skipped ") + e.what());
      ++mSkipped;
      return false;
    }
    const double latencyMs =
        std::chrono::duration<double, std::milli>(LiveClock::now() - f.capturedAt).count();
    mStats.add(r->cpuMs, latencyMs);
    if (r->tracking && r->tracking->lost) {
      ++mLost;
      warn("frame " + std::to_string(f.frame.index) + " lost: " + r->tracking->lostReason);
    }
    if (r->render && mFiles) mFiles->write(f.frame.index, *r->render);
    return true;
  }

  void warn(const std::string& what) const {
    if (!mGlobal.quiet) std::cerr << "warning: " << what << "\n";
  }

  const LiveArgs& mArgs;
  const GlobalArgs& mGlobal;
  MixedRealityPipeline& mPipeline;
  std::optional<LiveFiles>& mFiles;
  LiveStats mStats;
  std::size_t mSkipped = 0, mLost = 0;
};

/// Runs a session; returns the process's exit code (0, or 128 + the signal that ended it).
int runLive(const LiveArgs& args, const GlobalArgs& global) {
  const SceneFile file = sceneOf(args);
  std::unique_ptr<FrameSource> source = args.source.open();
  const SourceInfo& info = source->info();
  if (!info.hasDepth) throw InputError("source '" + args.source.spec + "' has no depth");
  const bool live = info.format == "openni2";  // a sensor: always real time, paced by itself
  const MixedRealityPipelineOptions options = pipelineOptions(file, args, info);

  CaptureOptions capture;
  capture.read = frameRange(file, args);
  capture.handOff = args.realtime || live ? HandOff::LatestFrame : HandOff::Lossless;
  capture.paced = args.realtime && !live;

  GlContext context;  // throws EnvironmentError without EGL
  MixedRealityPipeline pipeline(context, options, file.scene);
  std::optional<LiveFiles> files;
  if (!args.out.empty()) files.emplace(args, info.frameRate);

  const StopSignals signals;
  // In real time frames are dropped, so the processed count never reaches the source's: no total.
  const std::optional<std::size_t> total =
      capture.handOff == HandOff::Lossless ? framesToRead(info, capture.read) : std::nullopt;
  Progress progress("live", total, global.quiet, 30);
  LiveSession session(args, global, pipeline, files);
  std::size_t dropped = 0, skippedAtCapture = 0;
  LiveEnd end;
  {
    CaptureThread thread(*source, capture, [&](const FrameError& e) {
      if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
    });
    end = session.run(thread, signals, progress);
    dropped = thread.mailbox().dropped();
    skippedAtCapture = thread.skipped();
  }
  progress.finish();

  // Whatever ended the session, what was written so far is finalised.
  if (files) files->finish();
  json stats = session.stats().toJson(dropped, stageRates(options, file.scene));
  stats["skipped_frames"] = session.skipped() + skippedAtCapture;
  if (options.tracking) stats["lost_frames"] = session.lost();
  stats["interrupted"] = end.signal != 0;
  stats["camera"] = toJson(options.render.camera);
  addReportMeta(stats);
  if (files) writeTextAtomic(files->statsPath().string(), stats.dump(2) + "\n");
  if (end.error) std::rethrow_exception(end.error);
  if (session.stats().frames() == 0 && end.signal == 0) {
    throw InputError("no frame of '" + args.source.spec + "' in the requested range");
  }

  std::string summary = "live: " + std::to_string(session.stats().frames()) + " frames, " +
                        std::to_string(dropped) + " dropped";
  if (end.signal != 0)
    summary = "live: interrupted by " + std::string(signalName(end.signal)) + " after " +
              summary.substr(6);
  if (files) {
    summary += "; wrote " + (files->hasVideo() ? files->videoPath() + " and " : std::string()) +
               files->statsPath().string();
  }
  // The interruption is always reported; the summary of a complete session follows --quiet.
  if (end.signal != 0 || !global.quiet) std::cerr << summary << "\n";
  return end.signal != 0 ? 128 + end.signal : 0;
}

}  // namespace

void addLiveCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<LiveArgs>();
  CLI::App* cmd = app.add_subcommand(
      "live",
      "Stream a sensor (openni2://) or a recording through the whole pipeline with a measured "
      "frame budget; with --out writes live.mp4 and stats.json. The window is not available yet: "
      "--no-window is required");
  args->source.addTo(*cmd);
  cmd->add_option("--scene", args->scene,
                  "Scene file (YAML, as for 'geomr render'; its source is not used)");
  cmd->add_option("--out", args->out, "Output folder: live.mp4 (the composites) and stats.json");
  cmd->add_flag("--frames-out", args->framesOut, "Also write the composites as frame_i.png");
  addFormatOption(*cmd, args->format, "frame_i.exr with --frames-out");
  cmd->add_flag("--no-window", args->noWindow,
                "Run without a window (required: the window is not available yet)");
  cmd->add_flag("--no-render", args->noRender, "Run every stage but rendering");
  cmd->add_flag("--realtime", args->realtime,
                "Play a recording at its recorded rate, dropping frames the pipeline cannot keep "
                "up with (a live sensor is always real time)");
  cmd->add_option("--render-scale", args->renderScale,
                  "Render at this fraction of the conditioned resolution")
      ->check(inRange(0.1, 1.0));
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B");
  cmd->add_option("--poses", args->poses,
                  "given: the source's poses; estimate: track the camera and fuse (default: "
                  "estimate when the source has no poses)")
      ->check(CLI::IsMember({"given", "estimate"}));
  args->response.addTo(*cmd);
  // For tests only: an artificially slow stage (sleeps this long per frame), hidden from --help.
  cmd->add_option("--debug-stage-delay-ms", args->debugStageDelayMs)
      ->check(CLI::Range(0, 10000))
      ->group("");
  cmd->callback([args, &global] {
    if (!args->noWindow) {
      usageError("--no-window", "the live window is not available yet; run with --no-window");
    }
    if (args->framesOut && args->out.empty()) usageError("--frames-out", "needs --out DIR");
    if (args->format == ImageFormat::Exr && !args->framesOut) {
      usageError("--format", "exr needs --frames-out (live.mp4 is 8-bit)");
    }
    const int code = runLive(*args, global);
    if (code != 0) throw ExitStatus{code};  // 130 after SIGINT, 143 after SIGTERM
  });
}

}  // namespace geomr::cli
