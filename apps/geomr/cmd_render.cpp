// geomr render SCENE.yaml --out DIR [--source SOURCE] [--frames A:B] [--video FILE] [--fps F]
//                         [--aov] [--format png|exr] [--response R] [--stats FILE]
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
#include "geomr/lighting/edge_outliers.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "progress.hpp"
#include "render_run.hpp"
#include "report_meta.hpp"
#include "usage.hpp"
#include "video_output.hpp"

namespace geomr::cli {

std::string numberedFrameName(std::size_t index, const char* stem, const char* extension) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06zu.%s", stem, index, extension);
  return name;
}

cv::Mat linearComposite(const RenderOutput& r) {
  if (r.hdr.empty()) throw PreconditionError("linearComposite: rendered without AOVs (no hdr)");
  cv::Mat linear;
  r.hdr.convertTo(linear, CV_32FC3, r.exposure);
  return linear;
}

void writeFrameImage(const std::string& dir, std::size_t index, const RenderOutput& r,
                     ImageFormat format) {
  const bool exr = format == ImageFormat::Exr;
  const std::string path =
      (std::filesystem::path(dir) / numberedFrameName(index, "frame", exr ? "exr" : "png"))
          .string();
  writeImageAtomic(path, exr ? linearComposite(r) : r.image);
}

void addFormatOption(CLI::App& command, ImageFormat& format, const std::string& what) {
  command
      .add_option_function<std::string>(
          "--format",
          [&format](const std::string& name) {
            format = name == "exr" ? ImageFormat::Exr : ImageFormat::Png;
          },
          "png (8-bit display pictures, default) | exr: 32-bit float " + what +
              "; frame_i.exr is the linear HDR composite times the frame's display exposure (an "
              "untouched real pixel holds the camera pixel's radiance under --response, in every "
              "frame)")
      ->check(CLI::IsMember({"png", "exr"}));
}

void addFpsOption(CLI::App& command, std::optional<double>& fps) {
  command
      .add_option("--fps", fps,
                  "Frame rate of the MP4, frames per second (default: the source's, 30 for "
                  "7-Scenes, TUM and .oni)")
      ->check(inRange(1.0, 240.0));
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
  /// `fps`: the video's frame rate.
  RenderFiles(const RenderRunOptions& args, double fps) : mArgs(args), mOut(args.out) {
    fs::create_directories(mOut);
    if (mArgs.aov) fs::create_directories(mOut / "aov");
    if (!mArgs.video.empty()) mVideo.emplace(mArgs.video, fps);
  }

  /// intrinsics.json (and aov/intrinsics.json): the output camera and the crop.
  void writeIntrinsics(const CameraIntrinsics& k, const std::optional<cv::Rect>& crop) const {
    json j = toJson(k);
    if (crop) j["crop"] = toJson(*crop);
    if (mArgs.aov) writeTextAtomic((mOut / "aov" / "intrinsics.json").string(), j.dump(2) + "\n");
    writeTextAtomic((mOut / "intrinsics.json").string(), j.dump(2) + "\n");
  }

  void writeFrame(std::size_t index, const RenderOutput& r) {
    writeFrameImage(mOut.string(), index, r, mArgs.format);
    if (mArgs.aov && mArgs.format == ImageFormat::Exr) writeFloatAovs(index, r);
    if (mArgs.aov && mArgs.format == ImageFormat::Png) writeAovs(index, r);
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
    if (!r.ao.empty()) {
      cv::Mat ao8;
      r.ao.convertTo(ao8, CV_8U, 255.0);  // 255 = unoccluded
      writeImageAtomic(indexed(aov, "ao", index), ao8, false);
    }
  }

  /// --format exr: depth in metres (0: no surface), camera-frame normals, linear albedo, shadow
  /// ratio and virtual mask in [0, 1], ambient occlusion (1: unoccluded) where computed.
  void writeFloatAovs(std::size_t index, const RenderOutput& r) const {
    const fs::path aov = mOut / "aov";
    const auto write = [&](const char* stem, const cv::Mat& image, double scale) {
      cv::Mat f;
      image.convertTo(f, CV_MAKETYPE(CV_32F, image.channels()), scale);
      writeImageAtomic((aov / numberedFrameName(index, stem, "exr")).string(), f);
    };
    write("virtual_mask", r.virtualMask, 1.0 / 255.0);
    write("shadow", r.shadow, 1.0 / 255.0);
    write("normal", r.normal, 1.0);  // file R, G, B = x, y, z
    write("depth", r.depth, 1.0);
    write("albedo", r.albedo, 1.0 / 255.0);
    if (!r.ao.empty()) write("ao", r.ao, 1.0);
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
    // Speckles along occlusion edges (with the AOVs, which hold the virtual mask): the
    // renderer's, and apart those the camera image has itself.
    if (!r.render->virtualMask.empty()) {
      const cv::Mat& camera =
          r.conditioned.color.size() == r.render->image.size() ? r.conditioned.color : cv::Mat();
      const EdgeOutliers e = countEdgeOutliers(r.render->image, r.render->virtualMask, {}, camera);
      f["edge_outliers"] = e.count;
      f["edge_outliers_camera"] = e.cameraCount;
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

  json toJson(const GlContext& context, const CameraIntrinsics& k,
              const CameraResponse& camera) const {
    const auto frames = static_cast<double>(mFrames);
    json stats = {{"frames", mFrames},
                  {"camera", cli::toJson(camera)},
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
  RenderFiles files(args, args.fps.value_or(source->info().frameRate));
  MixedRealityPipelineOptions options = file.options;
  options.render.camera = args.response.applyTo(options.render.camera);
  options.aovs = args.aov || args.format == ImageFormat::Exr;  // exr needs the HDR read back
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
  json j = stats.toJson(context, *intrinsics, options.render.camera);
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
      "file in YAML); writes frame_i.png (or .exr), with --aov the G-Buffer channels and masks in "
      "aov/");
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
  addFpsOption(*cmd, args->run.fps);
  cmd->add_flag("--aov", args->run.aov,
                "Write aov/virtual_mask_i.png, shadow_i.png, normal_i.png, depth_i.png (uint16 "
                "mm), albedo_i.png, ao_i.png (where ambient occlusion is computed) and "
                "intrinsics.json; with --format exr aov/<name>_i.exr: depth in metres (0: none), "
                "camera-frame normals, linear albedo, shadow ratio, ao, virtual mask");
  addFormatOption(*cmd, args->run.format, "frame_i.exr and AOVs");
  args->run.response.addTo(*cmd);
  cmd->add_option("--stats", args->run.stats,
                  "Write per-pass GPU timings, CPU stages and the camera response (JSON)");
  cmd->callback([args, &global] {
    const SceneFile scene = readSceneFile(args->scene);
    RenderRunOptions run = args->run;
    if (!args->source.empty()) run.source = args->source;
    runRender(scene, run, global);
  });
}

}  // namespace geomr::cli
