// geomr render SCENE.yaml --out DIR [--source SOURCE] [--frames A:B] [--video FILE] [--aov]
//                         [--stats FILE]
//
// A thin caller of geomr::MixedRealityPipeline: opens the source, reads frames, writes the files
// and the statistics.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "progress.hpp"
#include "render_run.hpp"
#include "report_meta.hpp"
#include "usage.hpp"
#include "video_output.hpp"

namespace geomr::cli {

std::string numberedFrameName(std::size_t index, const char* stem) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06zu.png", stem, index);
  return name;
}

bool applyPoses(MixedRealityPipelineOptions& options, const std::string& poses,
                const SourceInfo& info, const std::string& spec) {
  if (poses == "given" && !info.hasPoses) {
    throw InputError("source '" + spec +
                     "' has no poses (poses: given); use estimate or --trajectory FILE");
  }
  const bool estimate = poses == "estimate" || (poses.empty() && !info.hasPoses);
  if (estimate) options.tracking = CameraTrackerOptions{};
  return estimate;
}

ReadOptions sceneFrameRange(const SceneFile& file, const std::string& frames) {
  ReadOptions read;
  if (file.firstFrame) read.first = *file.firstFrame;
  read.last = file.lastFrame;
  if (!frames.empty()) parseFrameRange(frames, read);
  return read;
}

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

std::string indexed(const fs::path& dir, const char* stem, std::size_t index) {
  return (dir / numberedFrameName(index, stem)).string();
}

/// The files of `geomr render`: frame_i.png, intrinsics.json, with --aov the aov/ folder, and the
/// video.
class RenderFiles {
 public:
  explicit RenderFiles(const RenderRunOptions& args) : mArgs(args), mOut(args.out) {
    fs::create_directories(mOut);
    if (mArgs.aov) fs::create_directories(mOut / "aov");
    if (!mArgs.video.empty()) mVideo.emplace(mArgs.video, mArgs.fps);
  }

  /// intrinsics.json (and aov/intrinsics.json): the output camera and the crop.
  void writeIntrinsics(const CameraIntrinsics& k, const std::optional<cv::Rect>& crop) const {
    json j = toJson(k);
    if (crop) j["crop"] = toJson(*crop);
    if (mArgs.aov) writeTextAtomic((mOut / "aov" / "intrinsics.json").string(), j.dump(2) + "\n");
    writeTextAtomic((mOut / "intrinsics.json").string(), j.dump(2) + "\n");
  }

  void writeFrame(std::size_t index, const RenderOutput& r) {
    writeImageAtomic(indexed(mOut, "frame", index), r.image);
    if (mArgs.aov) writeAovs(index, r);
    if (mVideo) mVideo->write(r.image);
  }

  void finish() {
    if (mVideo) mVideo->finish();
  }

 private:
  void writeAovs(std::size_t index, const RenderOutput& r) const {
    const fs::path aov = mOut / "aov";
    writeImageAtomic(indexed(aov, "virtual_mask", index), r.virtualMask, false);
    writeImageAtomic(indexed(aov, "shadow", index), r.shadow, false);
    cv::Mat n8;
    r.normal.convertTo(n8, CV_8UC3, 127.5, 127.5);  // x, y, z -> R, G, B
    writeImageAtomic(indexed(aov, "normal", index), n8);
    cv::Mat mm;
    r.depth.convertTo(mm, CV_16U, 1000.0);
    writeImageAtomic(indexed(aov, "depth", index), mm, false);
    writeImageAtomic(indexed(aov, "albedo", index), r.albedo);
  }

  const RenderRunOptions& mArgs;
  fs::path mOut;
  std::optional<Mp4Writer> mVideo;  ///< with --video
};

/// The `--stats` JSON, summed frame after frame.
class RenderStats {
 public:
  /// One frame: its pipeline result and the milliseconds spent writing its files.
  void add(const FrameResult& r, double writeMs) {
    const auto stage = [&](const char* name, const std::optional<double>& ms) {
      if (ms) mCpuSum[name] += *ms;
    };
    stage("condition", r.cpuMs.conditionMs);
    stage("normals", r.cpuMs.normalsMs);
    stage("tracking", r.cpuMs.trackingMs);
    stage("fusion", r.cpuMs.fusionMs);
    stage("environment", r.cpuMs.environmentMs);
    stage("light_estimation", r.cpuMs.lightEstimationMs);
    stage("render_call", r.cpuMs.renderMs);
    mCpuSum["write"] += writeMs;
    if (r.probeRefilter) addRefilter(*r.probeRefilter);
    if (r.light) addLight(r.conditioned.index, *r.light);
    json f = {{"frame", r.conditioned.index}, {"exposure", r.render->exposure}};
    for (const auto& [pass, ms] : r.render->gpuMs) {
      f["gpu_ms"][pass] = ms;
      mGpuSum[pass] += ms;
    }
    mPerFrame.push_back(f);
    ++mFrames;
  }

  std::size_t frames() const { return mFrames; }
  /// Mean GPU milliseconds per frame over every pass.
  double gpuMeanMs() const {
    double total = 0.0;
    for (const auto& [pass, ms] : mGpuSum) total += ms;
    return total / static_cast<double>(mFrames);
  }

  json toJson(const GlContext& context, const CameraIntrinsics& k) const {
    const auto frames = static_cast<double>(mFrames);
    json stats = {{"frames", mFrames},
                  {"renderer", context.renderer()},
                  {"platform", context.platform()},
                  {"width", k.width},
                  {"height", k.height}};
    for (const auto& [pass, ms] : mGpuSum) stats["gpu_ms_mean"][pass] = ms / frames;
    stats["gpu_ms_mean"]["total"] = gpuMeanMs();
    for (const auto& [stage, ms] : mCpuSum) stats["cpu_ms_mean"][stage] = ms / frames;
    if (mRefilters > 0) {
      stats["probe_refilter"] = {
          {"count", mRefilters},
          {"gpu_ms_mean",
           mRefiltersTimed ? mRefilterGpuMs / static_cast<double>(mRefiltersTimed) : 0.0},
          {"wall_ms_mean", mRefilterWallMs / static_cast<double>(mRefilters)}};
    }
    stats["per_frame"] = mPerFrame;
    if (!mEstimates.empty()) stats["estimated_light"] = mEstimates;
    return stats;
  }

 private:
  void addRefilter(const GlTiming& t) {
    if (!std::isnan(t.drawGpuMs)) {
      mRefilterGpuMs += t.drawGpuMs;
      ++mRefiltersTimed;
    }
    mRefilterWallMs += t.wallMs;
    ++mRefilters;
  }

  void addLight(std::size_t index, const EstimatedMainLight& light) {
    const LightEstimate& e = light.estimate;
    mEstimates.push_back(
        {{"frame", index},
         {"direction_world", {-e.towardsLight.x(), -e.towardsLight.y(), -e.towardsLight.z()}},
         {"illuminance", light.intensity},
         {"ambient_radiance", e.ambientRadiance},
         {"a", e.a},
         {"b", e.b},
         {"samples", e.samples}});
  }

  std::map<std::string, double> mGpuSum, mCpuSum;
  json mPerFrame = json::array(), mEstimates = json::array();
  double mRefilterGpuMs = 0.0, mRefilterWallMs = 0.0;
  std::size_t mRefilters = 0, mRefiltersTimed = 0, mFrames = 0;
};

struct RenderArgs {
  std::string scene;
  RenderRunOptions run;
  std::string source;
};

}  // namespace

json runRender(const SceneFile& file, const RenderRunOptions& args, const GlobalArgs& global) {
  const std::string spec = args.source.value_or(file.source);
  if (spec.empty()) {
    throw InputError("scene file '" + file.path + "' names no source (add 'source:' or --source)");
  }
  std::unique_ptr<FrameSource> source = openSource(spec);
  if (!source->info().hasDepth) throw InputError("source '" + spec + "' has no depth");
  const ReadOptions read = sceneFrameRange(file, args.frames);
  checkFrameRange(source->info(), read, spec);

  GlContext context;  // throws EnvironmentError without EGL
  RenderFiles files(args);
  MixedRealityPipelineOptions options = file.options;
  options.aovs = args.aov;
  const bool estimate =
      applyPoses(options, args.poses.empty() ? file.poses : args.poses, source->info(), spec);
  MixedRealityPipeline pipeline(context, options, file.scene);
  Progress progress("render", framesToRead(source->info(), read), global.quiet);
  RenderStats stats;
  std::optional<CameraIntrinsics> intrinsics;
  readFrames(*source, read, [&](const RgbdFrame& frame) {
    const FrameResult r = pipeline.process(frame);
    if (!intrinsics) {
      intrinsics = r.conditioned.intrinsics;
      files.writeIntrinsics(*intrinsics, pipeline.crop());
    }
    Stopwatch write;
    files.writeFrame(r.conditioned.index, *r.render);
    stats.add(r, write.elapsedMs());
    progress.update(stats.frames());
    return true;
  });
  progress.finish();
  files.finish();
  if (stats.frames() == 0) throw InputError("no frame of '" + spec + "' in the requested range");
  json j = stats.toJson(context, *intrinsics);
  j["poses"] = estimate ? "estimate" : "given";
  addReportMeta(j);
  if (!args.stats.empty()) writeTextAtomic(args.stats, j.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "render: " << stats.frames() << " frames at " << intrinsics->width << " x "
              << intrinsics->height << " on " << context.renderer() << ", GPU " << stats.gpuMeanMs()
              << " ms per frame\n";
  }
  return j;
}

void addRenderCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render",
      "Render virtual objects, lights, shadows and manipulations over an RGB-D source (scene "
      "file in YAML); writes frame_i.png, with --aov the G-Buffer channels and masks in aov/");
  cmd->add_option("SCENE", args->scene, "Scene file (YAML)")->required();
  cmd->add_option("--out", args->run.out, "Output folder")->required();
  cmd->add_option("--source", args->source, "Source string, replaces the scene file's");
  cmd->add_option("--frames", args->run.frames, "Half-open 0-based frame range A:B");
  cmd->add_option("--poses", args->run.poses,
                  "given (the source's) or estimate (track the camera and fuse, docs/design.md "
                  "section 5); replaces the scene file's poses: (default: given when the source "
                  "has poses, else estimate)")
      ->check(CLI::IsMember({"given", "estimate"}));
  cmd->add_option("--video", args->run.video, "Also write an MP4 video of the frames");
  cmd->add_flag("--aov", args->run.aov,
                "Write aov/virtual_mask_i.png, shadow_i.png, normal_i.png, depth_i.png (uint16 "
                "mm), albedo_i.png and intrinsics.json");
  cmd->add_option("--stats", args->run.stats, "Write per-pass GPU timings and CPU stages (JSON)");
  cmd->callback([args, &global] {
    const SceneFile scene = readSceneFile(args->scene);
    RenderRunOptions run = args->run;
    if (!args->source.empty()) run.source = args->source;
    runRender(scene, run, global);
  });
}

}  // namespace geomr::cli
