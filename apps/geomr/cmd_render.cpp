// geomr render SCENE.yaml --out DIR [--source SOURCE] [--frames A:B] [--video FILE] [--aov]
//                         [--stats FILE]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/gl_ibl.hpp"
#include "geomr/lighting/ibl.hpp"
#include "geomr/lighting/light_estimation.hpp"
#include "geomr/lighting/tone_mapping.hpp"
#include "geomr/normals/plane_blended_normals.hpp"
#include "progress.hpp"
#include "render_run.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

std::string indexed(const fs::path& dir, const char* stem, std::size_t index) {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06zu.png", stem, index);
  return (dir / name).string();
}

/// Mean display-linear camera luminance after inverse tone mapping (HDR radiance).
float meanCameraRadiance(const cv::Mat& color, float knee, float exposure) {
  double sum = 0.0;
  int n = 0;
  for (int y = 0; y < color.rows; y += 4) {
    for (int x = 0; x < color.cols; x += 4) {
      const cv::Vec3b c = color.at<cv::Vec3b>(y, x);
      const float w[3] = {0.2126f, 0.7152f, 0.0722f};
      for (int ch = 0; ch < 3; ++ch) {
        sum += w[ch] * inverseToneMap(srgbToLinear(c[ch] / 255.0f), knee) / exposure;
      }
      ++n;
    }
  }
  return n ? static_cast<float>(sum / n) : 0.0f;
}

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
  ReadOptions read;
  if (file.firstFrame) read.first = *file.firstFrame;
  read.last = file.lastFrame;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);

  GlContext context;  // throws EnvironmentError without EGL
  const fs::path out(args.out);
  fs::create_directories(out);
  if (args.aov) fs::create_directories(out / "aov");

  RenderScene scene = file.scene;
  DepthConditioner conditioner;
  PlaneBlendedNormals
      planeNormals;  // normals of real surfaces: plane-blended (docs/design.md section 4)
  std::unique_ptr<Renderer> renderer;
  std::optional<CameraIntrinsics> intrinsics;
  std::optional<cv::VideoWriter> video;
  std::optional<RigidTransform> firstPose;
  LightEstimationOptions estimation;
  estimation.toneMapKnee = file.options.toneMapKnee;
  MainLightTracker tracker(estimation);
  // Environment estimated from the camera frames (scene `environment: {type: estimated}`).
  std::unique_ptr<EnvironmentEstimator> environment;
  std::optional<PrefilteredEnvironment> probe;
  std::unique_ptr<GlPrefilter> glPrefilter;
  double refilterGpuMs = 0.0, refilterWallMs = 0.0;
  std::size_t refilters = 0, refiltersTimed = 0;
  float environmentRadiance = 0.0f;  // mean luminance of the estimated environment's diffuse probe
  PrefilterOptions prefilter;
  if (file.estimatedEnvironment) {
    EnvironmentOptions eo;
    eo.method = file.estimatedEnvironment->method;
    eo.faceSize = file.estimatedEnvironment->faceSize;
    eo.backend = file.estimatedEnvironment->backend;
    // The GL backend renders in the renderer's context, between frames.
    environment = std::make_unique<EnvironmentEstimator>(eo, &context);
    prefilter.specular.size = eo.faceSize;
    prefilter.specular.levels = std::min(7, 1 + static_cast<int>(std::log2(eo.faceSize)));
    prefilter.irradianceSize = std::min(32, eo.faceSize);
  }

  Progress progress("render", framesToRead(source->info(), read), global.quiet);
  std::map<std::string, double> gpuSum, cpuSum;
  json perFrame = json::array();
  std::size_t done = 0;
  json estimates = json::array();

  readFrames(*source, read, [&](const RgbdFrame& frame) {
    auto t0 = Clock::now();
    const ConditionedFrame c = conditioner.process(frame);
    cpuSum["condition"] += msSince(t0);
    t0 = Clock::now();
    const PlaneBlendedNormals::Result blended =
        planeNormals.process(c.depth, c.intrinsics, c.cameraToWorld);
    const cv::Mat& normals = blended.normals;
    cpuSum["normals"] += msSince(t0);
    if (!renderer) {
      intrinsics = c.intrinsics;
      renderer = std::make_unique<Renderer>(context, c.intrinsics, file.options);
      json k = toJson(c.intrinsics);
      if (conditioner.crop()) k["crop"] = toJson(*conditioner.crop());
      if (args.aov) writeTextAtomic((out / "aov" / "intrinsics.json").string(), k.dump(2) + "\n");
      writeTextAtomic((out / "intrinsics.json").string(), k.dump(2) + "\n");
    }
    // World frame: the source's pose frame; without poses, the first camera's frame.
    RigidTransform pose;
    if (c.cameraToWorld) {
      pose = *c.cameraToWorld;
    } else if (!firstPose) {
      firstPose = RigidTransform::identity();
    }
    FrameInput input{c.color, c.depth, normals, {}, pose};
    if (!file.regions.empty()) {
      input.regions = cv::Mat::zeros(c.depth.size(), CV_8UC1);
      scene.realMaterials.resize(1);
      for (std::size_t r = 0; r < file.regions.size(); ++r) {
        const cv::Rect rect = file.regions[r].rect & cv::Rect(0, 0, c.depth.cols, c.depth.rows);
        input.regions(rect).setTo(static_cast<int>(r + 1));
        scene.realMaterials.push_back(file.regions[r].material);
      }
    }
    if (environment) {
      t0 = Clock::now();
      environment->add(c.color, c.intrinsics, c.cameraToWorld);
      if (!probe || done % static_cast<std::size_t>(file.estimatedEnvironment->every) == 0) {
        const Cubemap estimate = environment->environment();
        // The probe is refiltered on the GPU (GGX mips; SH2 diffuse on the CPU); the DFG table is
        // made once.
        if (!probe) {
          probe.emplace();
          if (prefilter.dfgSize > 0)
            probe->dfg = computeDfg(prefilter.dfgSize, prefilter.dfgSamples);
          glPrefilter = std::make_unique<GlPrefilter>(context);
        }
        glPrefilter->refilter(*probe, estimate, prefilter);
        const GlTiming& pt = glPrefilter->lastTiming();
        if (!std::isnan(pt.drawGpuMs)) {
          refilterGpuMs += pt.drawGpuMs;
          ++refiltersTimed;
        }
        refilterWallMs += pt.wallMs;
        ++refilters;
        auto maps = std::make_shared<EnvironmentMaps>();
        for (const Cubemap& mip : probe->specular) maps->specular.push_back(mip.faces);
        maps->irradiance = probe->irradiance.faces;
        maps->dfg = probe->dfg;
        scene.environment.source = Environment::Source::Maps;
        scene.environment.maps = maps;
        // The ambient level the estimated main light is anchored to: the mean luminance of the
        // diffuse probe (the cosine-weighted mean radiance around each normal).
        double sum = 0.0, texels = 0.0;
        for (const cv::Mat& face : maps->irradiance) {
          const cv::Scalar m = cv::mean(face);
          sum += 0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2];
          texels += 1.0;
        }
        environmentRadiance = static_cast<float>(sum / texels);
      }
      cpuSum["environment"] += msSince(t0);
    }
    if (!file.estimatedLights.empty()) {
      t0 = Clock::now();
      const Eigen::Matrix3f rot = pose.rotation().cast<float>();
      const auto e = tracker.update(c.color, c.depth, normals, rot);
      cpuSum["light_estimation"] += msSince(t0);
      if (e) {
        // The fitted ratio of direct to ambient light, anchored to the ambient the renderer
        // uses: the camera image's mean radiance, the estimated probe's, or the constant one.
        float ambient = scene.environment.radiance.mean() * scene.environment.intensity;
        if (scene.environment.source == Environment::Source::CameraImage) {
          ambient = meanCameraRadiance(c.color, file.options.toneMapKnee,
                                       file.options.exposure.fixedExposure) *
                    scene.environment.intensity;
        } else if (scene.environment.source == Environment::Source::Maps) {
          ambient = environmentRadiance * scene.environment.intensity;
        }

        for (std::size_t i : file.estimatedLights) {
          scene.lights[i].direction = -e->towardsLight;
          scene.lights[i].intensity =
              file.scene.lights[i].intensity * e->illuminanceForAmbient(ambient);
        }
        estimates.push_back({{"frame", c.index},
                             {"direction_world",
                              {-e->towardsLight.x(), -e->towardsLight.y(), -e->towardsLight.z()}},
                             {"illuminance", scene.lights[file.estimatedLights[0]].intensity},
                             {"ambient_radiance", e->ambientRadiance},
                             {"a", e->a},
                             {"b", e->b},
                             {"samples", e->samples}});
      }
    }
    t0 = Clock::now();
    const RenderOutput r = renderer->render(scene, input, args.aov);
    cpuSum["render_call"] += msSince(t0);
    t0 = Clock::now();
    writeImageAtomic(indexed(out, "frame", c.index), r.image);
    if (args.aov) {
      const fs::path aov = out / "aov";
      writeImageAtomic(indexed(aov, "virtual_mask", c.index), r.virtualMask, false);
      writeImageAtomic(indexed(aov, "shadow", c.index), r.shadow, false);
      cv::Mat n8;
      r.normal.convertTo(n8, CV_8UC3, 127.5, 127.5);  // x, y, z -> R, G, B
      writeImageAtomic(indexed(aov, "normal", c.index), n8);
      cv::Mat mm;
      r.depth.convertTo(mm, CV_16U, 1000.0);
      writeImageAtomic(indexed(aov, "depth", c.index), mm, false);
      writeImageAtomic(indexed(aov, "albedo", c.index), r.albedo);
    }
    if (!args.video.empty()) {
      if (!video) {
        video.emplace();
        const cv::Size size(r.image.cols, r.image.rows);
        for (const char* codec : {"avc1", "mp4v"}) {
          if (video->open(args.video,
                          cv::VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]), args.fps,
                          size)) {
            break;
          }
        }
        if (!video->isOpened()) {
          throw EnvironmentError("cannot write the video '" + args.video +
                                 "' (OpenCV's FFmpeg backend has neither H.264 nor MPEG-4)");
        }
      }
      cv::Mat bgr;
      cv::cvtColor(r.image, bgr, cv::COLOR_RGB2BGR);
      video->write(bgr);
    }
    cpuSum["write"] += msSince(t0);
    json f = {{"frame", c.index}, {"exposure", r.exposure}};
    for (const auto& [pass, ms] : r.gpuMs) {
      f["gpu_ms"][pass] = ms;
      gpuSum[pass] += ms;
    }
    perFrame.push_back(f);
    progress.update(++done);
    return true;
  });
  progress.finish();
  if (video) video->release();
  if (done == 0) throw InputError("no frame of '" + spec + "' in the requested range");
  json stats = {{"frames", done},
                {"renderer", context.renderer()},
                {"platform", context.platform()},
                {"width", intrinsics->width},
                {"height", intrinsics->height}};
  double gpuTotal = 0.0;
  for (const auto& [pass, ms] : gpuSum) {
    stats["gpu_ms_mean"][pass] = ms / static_cast<double>(done);
    gpuTotal += ms;
  }
  stats["gpu_ms_mean"]["total"] = gpuTotal / static_cast<double>(done);
  for (const auto& [stage, ms] : cpuSum)
    stats["cpu_ms_mean"][stage] = ms / static_cast<double>(done);
  if (refilters > 0) {
    stats["probe_refilter"] = {
        {"count", refilters},
        {"gpu_ms_mean", refiltersTimed ? refilterGpuMs / static_cast<double>(refiltersTimed) : 0.0},
        {"wall_ms_mean", refilterWallMs / static_cast<double>(refilters)}};
  }
  stats["per_frame"] = perFrame;
  if (!estimates.empty()) stats["estimated_light"] = estimates;
  if (!args.stats.empty()) writeTextAtomic(args.stats, stats.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "render: " << done << " frames at " << intrinsics->width << " x "
              << intrinsics->height << " on " << context.renderer() << ", GPU "
              << gpuTotal / static_cast<double>(done) << " ms per frame\n";
  }
  return stats;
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
