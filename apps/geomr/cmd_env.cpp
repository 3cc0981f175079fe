// geomr env SOURCE --method single|lut|stitch|stitch+lut|stitch+nn --out DIR [--frames A:B]
//                  [--size N] [--every K] [--model FILE] [--nn-every K] [--backend cpu|gl]
// geomr env-eval PANORAMA... --out DIR: synthetic camera paths through real panoramas, every method
// scored against the truth.

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/environment/evaluation.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "progress.hpp"
#include "report_meta.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kPi = 3.14159265358979323846;

/// The largest |coordinate| of --probe, metres: a room-scale probe, far inside the range where the
/// single-precision stitching keeps millimetres.
constexpr double kMaxProbeCoordinate = 1e4;

/// --probe: each coordinate a finite number within +-kMaxProbeCoordinate (CLI::Range lets NaN
/// through).
const CLI::Validator kProbeCoordinate(
    [](std::string& text) -> std::string {
      double value = 0.0;
      if (CLI::detail::lexical_cast(text, value) && std::abs(value) <= kMaxProbeCoordinate) {
        return {};
      }
      return "coordinate '" + text + "' (expected a finite number of metres within +-1e4)";
    },
    "|X|, |Y|, |Z| <= 1e4");

/// Largest cube face of env and env-eval: 6 x 2048^2 float RGB + coverage is 400 MiB per cube,
/// and the estimators keep a few (issue 20: --size 8192 took 5.5 GB).
constexpr int kMaxFaceSize = 2048;
/// Largest env-eval camera image side, pixels, and frames per camera path (each path is
/// rendered and estimated frame by frame, for every method).
constexpr int kMaxEvalImageSize = 4096, kMaxEvalFrames = 10000;
/// Largest --every / --nn-every: a million frames, far beyond any recording.
constexpr int kMaxEvery = 1000000;

/// $XDG_CACHE_HOME/geomr or ~/.cache/geomr (empty when neither is set).
std::string defaultCacheDir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    return (fs::path(x) / "geomr").string();
  if (const char* h = std::getenv("HOME"); h && *h)
    return (fs::path(h) / ".cache" / "geomr").string();
  return {};
}

struct EnvArgs {
  SourceArgs source;
  std::string method = "stitch+lut";
  std::string out;
  std::string frames;
  int size = 0;
  int every = 0;
  std::string response = "srgb";
  float exposure = 1.0f;
  float white = 8.0f;
  double centreFraction = 0.0;
  std::string lutCache = defaultCacheDir();
  std::vector<double> probe{0.0, 0.0, 0.0};
  std::string model;  // stitch+nn; empty: the bundled data/models/inpainting.onnx
  int nnEvery = 1;
  std::string backend = "cpu";
};

/// Coverage of a cube map as an equirectangular 8-bit picture, 255 = fully seen.
cv::Mat coveragePicture(const Cubemap& coverage, int width) {
  cv::Mat c = cubemapToEquirect(coverage, width), out;
  c.convertTo(out, CV_8U, 255.0);
  return out;
}

void writeOutputs(const fs::path& dir, const std::string& suffix, const EnvironmentEstimator& est,
                  int width, const CameraResponse& display, bool exr) {
  const cv::Mat pano = cubemapToEquirect(est.environment(), width);
  // writeImageAtomic turns RGB into OpenCV's BGR, so the EXR's R, G, B channels are R, G, B.
  if (exr) writeImageAtomic((dir / ("panorama" + suffix + ".exr")).string(), pano, true);
  writeImageAtomic((dir / ("panorama" + suffix + ".png")).string(), radianceToSrgb8(pano, display));
  writeImageAtomic((dir / ("coverage" + suffix + ".png")).string(),
                   coveragePicture(est.coverage(), width), false);
}

void runEnv(const EnvArgs& a, const GlobalArgs& global) {
  EnvironmentOptions o;
  o.method = parseEnvironmentMethod(a.method);
  const bool lutOnly =
      o.method == EnvironmentMethod::SingleImage || o.method == EnvironmentMethod::Lut;
  o.faceSize = a.size > 0 ? a.size : (lutOnly ? 512 : 256);
  o.camera = CameraResponse{*parseResponseCurve(a.response), a.exposure, a.white};
  o.centreFraction = a.centreFraction;
  o.lutCacheDir = a.lutCache;
  o.stitching.probePosition = Eigen::Vector3d(a.probe[0], a.probe[1], a.probe[2]);
  o.inpaintModel =
      a.model.empty() ? (fs::path(bundledDataDir()) / "models/inpainting.onnx").string() : a.model;
  o.nnEvery = a.nnEvery;
  o.backend = parseEnvironmentBackend(a.backend);
  // --nn-every and --every are checked by their ranges; these depend on each other or --method.
  validateFlags("--size, --exposure, --white, --centre-fraction", [&] { o.validate(); });
  std::unique_ptr<FrameSource> source = a.source.open();
  ReadOptions read;
  read.skipBadFrames = a.source.skipBadFrames;
  if (!a.frames.empty()) parseFrameRange(a.frames, read);
  checkFrameRange(source->info(), read, a.source.spec);
  const bool stitching = !lutOnly;
  if (stitching && !source->info().hasPoses) {
    throw InputError("source '" + a.source.spec + "' has no camera poses; method '" + a.method +
                     "' needs them (single and lut do not)");
  }
  const fs::path out(a.out);
  fs::create_directories(out);
  if (a.every > 0) fs::create_directories(out / "snapshots");

  const std::optional<std::size_t> total = framesToRead(source->info(), read);
  Progress progress("env", total, global.quiet);
  std::unique_ptr<GlContext> context;
  if (o.backend == EnvironmentBackend::Gl) {
    try {
      context = std::make_unique<GlContext>();
    } catch (const EnvironmentError& e) {
      throw EnvironmentError(std::string("--backend gl: ") + e.what() +
                             "; use --backend cpu (the default) on this machine");
    }
  }
  EnvironmentEstimator est(o, context.get());
  const int width = 2 * o.faceSize;
  std::size_t done = 0;
  std::string lutWarned;  // the last damaged-cache message printed
  const ReadSummary summary = readFrames(
      *source, read,
      [&](const RgbdFrame& frame) {
        est.add(frame);
        const std::string& damage = est.lutCache().damage;
        if (!damage.empty() && damage != lutWarned && !global.quiet) {
          std::cerr << "warning: damaged LUT cache file rebuilt: " << damage << "\n";
        }
        lutWarned = damage;
        ++done;
        if (a.every > 0 && done % a.every == 0) {
          char suffix[32];
          std::snprintf(suffix, sizeof suffix, "_%06zu", frame.index);
          writeOutputs(out / "snapshots", suffix, est, width, o.camera, false);
        }
        progress.update(done);
        return true;
      },
      [&](const FrameError& e) {
        if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
      });
  progress.finish();
  if (est.frames() == 0) throw InputError("no frame of '" + a.source.spec + "' could be used");
  writeOutputs(out, "", est, width, o.camera, true);

  // Solid-angle share seen (coverage >= 0.5).
  const Cubemap cov = est.coverage();
  double seen = 0, all = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < cov.size(); ++y)
      for (int x = 0; x < cov.size(); ++x) {
        const double w = cubeTexelSolidAngle(x, y, cov.size());
        all += w;
        if (cov.faces[f].at<float>(y, x) >= 0.5f) seen += w;
      }
  json stats = {{"method", a.method},
                {"face_size", o.faceSize},
                {"panorama_size", {width, width / 2}},
                {"frames", summary.framesRead},
                {"frames_skipped", summary.framesSkipped},
                {"ms_per_frame", est.meanMillisecondsPerFrame()},
                {"coverage", seen / all},
                {"inverse_tone_mapping", {{"exposure", a.exposure}, {"white", a.white}}},
                {"camera_response", a.response},
                {"probe_position_m", a.probe},
                {"lut_from_cache", est.lutCache().loaded},
                {"backend", a.backend}};
  if (context) {
    stats["gl_renderer"] = context->renderer();
    stats["gpu_ms_per_frame"] = est.meanGpuMillisecondsPerFrame();
    stats["gl_draw_wall_ms_per_frame"] = est.meanGlDrawWallMillisecondsPerFrame();
  }
  if (o.method == EnvironmentMethod::StitchNn) stats["inpaint_model"] = o.inpaintModel;
  addReportMeta(stats);
  writeTextAtomic((out / "stats.json").string(), stats.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "env: " << summary.framesRead << " frames, " << est.meanMillisecondsPerFrame()
              << " ms per frame, coverage " << seen / all << "\n";
    if (context) {
      std::cerr << "env: GL (" << context->renderer() << "): draws "
                << est.meanGlDrawWallMillisecondsPerFrame() << " ms per frame to glFinish, "
                << est.meanGpuMillisecondsPerFrame()
                << " ms by GL_TIME_ELAPSED (uploads and read-backs not included; single image "
                   "and the network stay on the CPU)\n";
    }
  }
}

// --- env-eval
// -------------------------------------------------------------------------------------

struct EvalArgs {
  std::vector<std::string> panoramas;
  std::string out;
  double fovDegrees = 60.0;
  int width = 320;
  int height = 240;
  int size = 128;
  int frames = 40;
  double roomRadius = 3.0;
  std::string camera = "srgb";  // the response the synthetic camera frames are taken with
  std::string response;         // the estimators' response; empty: the camera's
};

/// Labels a tile (in place) in its top-left corner.
void label(cv::Mat& tile, const std::string& text) {
  cv::putText(tile, text, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 3, cv::LINE_AA);
  cv::putText(tile, text, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1, cv::LINE_AA);
}

std::vector<std::string> expandPanoramas(const std::vector<std::string>& in) {
  std::vector<std::string> files;
  for (const std::string& p : in) {
    if (fs::is_directory(p)) {
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(p)) {
        const std::string ext = e.path().extension().string();
        if (ext == ".hdr" || ext == ".exr") found.push_back(e.path().string());
      }
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(p);
    }
  }
  if (files.empty()) throw InputError("env-eval: no .hdr or .exr panoramas given");
  return files;
}

void runEval(const EvalArgs& a, const GlobalArgs& global) {
  // The ranges of --size, --frames, --width, --height and --fov are their checks.
  if (a.size % 2) usageError("--size", std::to_string(a.size) + " is odd (expected even)");
  const std::vector<std::string> files = expandPanoramas(a.panoramas);
  const fs::path out(a.out);
  fs::create_directories(out);
  const CameraIntrinsics k =
      CameraIntrinsics::fromHorizontalFov(a.width, a.height, a.fovDegrees * kPi / 180.0);
  const CameraPath paths[3] = {CameraPath::Rotation, CameraPath::RotationTranslation,
                               CameraPath::HandHeld};
  const EnvironmentMethod methods[4] = {EnvironmentMethod::Stitch, EnvironmentMethod::StitchLut,
                                        EnvironmentMethod::Lut, EnvironmentMethod::SingleImage};
  const int pw = 2 * a.size;
  json report = {
      {"camera", {{"width", a.width}, {"height", a.height}, {"hfov_degrees", a.fovDegrees}}},
      {"face_size", a.size},
      {"frames_per_path", a.frames},
      {"room_radius_m", a.roomRadius},
      {"camera_response", a.camera},
      {"estimator_response", a.response.empty() ? a.camera : a.response},
      {"metric_display", "reinhard, white 8, at the panorama's auto exposure"},
      {"metric",
       "PSNR (dB) and SSIM on tone-mapped sRGB [0,1], solid-angle weighted, over "
       "texels with coverage >= 0.5; *_all over the whole sphere; *_camera over the same "
       "texels through the camera's response at the same exposure"},
      {"results", json::array()}};
  Progress progress("env-eval", files.size() * 3, global.quiet, 1);
  std::size_t done = 0;
  std::string html =
      "<!doctype html><meta charset=utf-8><title>geomr env-eval</title><body>"
      "<h1>Environment estimation against real panoramas</h1><p>Tiles: truth, "
      "stitch, stitch+lut, lut, single, stitching coverage.</p>";
  for (const std::string& file : files) {
    const cv::Mat pano = readPanoramaFile(file, global.quiet);
    const std::string name = fs::path(file).stem().string();
    // One exposure for the camera, the estimators and the display of the comparison; the
    // comparison is always seen through Reinhard's curve so that scores of different camera
    // responses can be compared.
    const float exposure = autoExposure(pano);
    const CameraResponse camera{*parseResponseCurve(a.camera), exposure, 8.0f};
    const CameraResponse response{*parseResponseCurve(a.response.empty() ? a.camera : a.response),
                                  exposure, 8.0f};
    const CameraResponse curve = CameraResponse::reinhard(exposure);
    cv::Mat truth;
    cv::resize(pano, truth, cv::Size(pw, pw / 2), 0, 0, cv::INTER_AREA);
    for (CameraPath path : paths) {
      std::vector<std::unique_ptr<EnvironmentEstimator>> ests;
      for (EnvironmentMethod m : methods) {
        EnvironmentOptions o;
        o.method = m;
        o.faceSize = a.size;
        o.camera = response;
        ests.push_back(std::make_unique<EnvironmentEstimator>(o));
      }
      for (const RigidTransform& pose : makeCameraPath(path, a.frames)) {
        const cv::Mat image = renderCameraView(pano, k, pose, camera, a.roomRadius);
        for (auto& e : ests) e->add(image, k, pose);
      }
      std::vector<cv::Mat> tiles{radianceToSrgb8(truth, curve)};
      label(tiles[0], "truth");
      json entry = {{"panorama", name}, {"path", toString(path)}, {"methods", json::object()}};
      for (std::size_t i = 0; i < ests.size(); ++i) {
        const cv::Mat est = cubemapToEquirect(ests[i]->environment(), pw);
        cv::Mat cov;
        cv::extractChannel(cubemapToEquirect(ests[i]->coverage(), pw), cov, 0);
        const PanoramaComparison c = comparePanoramas(est, truth, cov, curve);
        const PanoramaComparison all = comparePanoramas(est, truth, cv::Mat(), curve);
        // Seen through the camera's own response: what the camera could record (a clipping
        // camera cannot see highlights, which the Reinhard display above still counts).
        const PanoramaComparison seen = comparePanoramas(est, truth, cov, camera);
        entry["methods"][toString(methods[i])] = {
            {"coverage", c.coverage},   {"psnr", c.psnr},
            {"ssim", c.ssim},           {"psnr_all", all.psnr},
            {"ssim_all", all.ssim},     {"psnr_camera", seen.psnr},
            {"ssim_camera", seen.ssim}, {"ms_per_frame", ests[i]->meanMillisecondsPerFrame()}};
        tiles.push_back(radianceToSrgb8(est, curve));
        char text[96];
        std::snprintf(text, sizeof text, "%s %.1f dB", toString(methods[i]), c.psnr);
        label(tiles.back(), text);
      }
      cv::Mat cov8 = coveragePicture(ests[0]->coverage(), pw), cov3;
      // The stitching coverage alone (255 = fully seen), e.g. as hole masks for inpainting
      // evaluation (tools/train_inpainting/evaluate.py --env-eval).
      const std::string coverageFile = name + "_" + toString(path) + "_coverage.png";
      writeImageAtomic((out / coverageFile).string(), cov8, false);
      entry["coverage_picture"] = coverageFile;
      cv::cvtColor(cov8, cov3, cv::COLOR_GRAY2RGB);
      label(cov3, "coverage");
      tiles.push_back(cov3);
      cv::Mat top, bottom, grid;
      cv::hconcat(std::vector<cv::Mat>(tiles.begin(), tiles.begin() + 3), top);
      cv::hconcat(std::vector<cv::Mat>(tiles.begin() + 3, tiles.end()), bottom);
      cv::vconcat(top, bottom, grid);
      const std::string picture = name + "_" + toString(path) + ".png";
      writeImageAtomic((out / picture).string(), grid);
      entry["picture"] = picture;
      html += "<h2>" + name + " / " + toString(path) + "</h2><img src=\"" + picture + "\"><pre>" +
              entry["methods"].dump(1) + "</pre>";
      report["results"].push_back(entry);
      progress.update(++done);
    }
  }
  progress.finish();
  // Means over panoramas per path and method.
  json summary = json::object();
  for (CameraPath path : paths) {
    for (EnvironmentMethod m : methods) {
      double psnr = 0, ssim = 0, cov = 0, psnrCamera = 0;
      int n = 0;
      for (const json& r : report["results"]) {
        if (r["path"] != toString(path)) continue;
        const json& v = r["methods"][toString(m)];
        psnr += v["psnr"].get<double>();
        ssim += v["ssim"].get<double>();
        cov += v["coverage"].get<double>();
        psnrCamera += v["psnr_camera"].get<double>();
        ++n;
      }
      summary[toString(path)][toString(m)] = {{"psnr", psnr / n},
                                              {"ssim", ssim / n},
                                              {"coverage", cov / n},
                                              {"psnr_camera", psnrCamera / n}};
    }
  }
  report["mean"] = summary;
  addReportMeta(report);
  writeTextAtomic((out / "report.json").string(), report.dump(2) + "\n");
  writeTextAtomic((out / "index.html").string(),
                  html + "<h2>Means</h2><pre>" + summary.dump(2) + "</pre></body>\n");
  if (!global.quiet) std::cerr << "env-eval: " << summary.dump() << "\n";
}

}  // namespace

void addEnvCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<EnvArgs>();
  CLI::App* cmd = app.add_subcommand(
      "env",
      "Estimate the environment from the camera (docs/design.md section 9): DIR/panorama.exr "
      "(linear, "
      "equirectangular 2N x N), panorama.png (tone-mapped), coverage.png, stats.json");
  args->source.addTo(*cmd);
  cmd->add_option("--method", args->method,
                  "single | lut | stitch | stitch+lut (default) | stitch+nn (stitching "
                  "alpha-blended over the neural completion, docs/design.md section 9.4)")
      ->check(CLI::IsMember({"single", "lut", "stitch", "stitch+lut", "stitch+nn"}));
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->add_option("--size", args->size,
                  "Cube face size N, even, 2 to " + std::to_string(kMaxFaceSize) +
                      " (default 512 for single/lut, 256 otherwise)")
      ->check(CLI::Range(0, kMaxFaceSize));
  cmd->add_option("--every", args->every, "Also write snapshots/ every K frames (0: none)")
      ->check(CLI::Range(0, kMaxEvery));
  cmd->add_option("--response", args->response,
                  "Camera response that linearises the frames (docs/design.md section 7): srgb "
                  "(standard camera, default) | srgb+knee (highlight expansion) | reinhard")
      ->check(CLI::IsMember({"srgb", "srgb+knee", "reinhard"}));
  cmd->add_option("--exposure", args->exposure,
                  "Camera exposure e: radiance = f^-1(c) / e, > 0 (default 1)");
  cmd->add_option("--white", args->white,
                  "reinhard: e x radiance of a saturated pixel, > 0 (default 8)");
  cmd->add_option("--centre-fraction", args->centreFraction,
                  "Single image / LUT f, between 0.5 and 1 exclusive (default: thesis formula)");
  cmd->add_option("--lut-cache", args->lutCache, "Folder for cached LUT files ('' to disable)");
  cmd->add_option("--probe", args->probe,
                  "Probe position X Y Z, world frame, metres, each within +-1e4 (default origin)")
      ->expected(3)
      ->check(kProbeCoordinate);
  cmd->add_option("--model", args->model,
                  "stitch+nn: ONNX inpainting model (default: bundled models/inpainting.onnx)");
  cmd->add_option("--nn-every", args->nnEvery,
                  "stitch+nn: run the network every K frames, reuse it in between (default 1)")
      ->check(CLI::Range(1, kMaxEvery));
  cmd->add_option("--backend", args->backend,
                  "cpu (default) | gl: the LUT and stitching on OpenGL 4.5 through headless EGL "
                  "(llvmpipe without a GPU); single image and the network stay on the CPU; "
                  "fails with an error where no EGL context can be made")
      ->check(CLI::IsMember({"cpu", "gl"}));
  cmd->callback([args, &global] { runEnv(*args, global); });

  auto eval = std::make_shared<EvalArgs>();
  CLI::App* ev = app.add_subcommand(
      "env-eval",
      "Synthesise camera paths (rotation, translation <= 0.5 m, hand-held) through real "
      "panoramas, run every method, score coverage and PSNR/SSIM: report.json, "
      "index.html, one picture and one stitching-coverage mask per panorama and path");
  ev->add_option("PANORAMA", eval->panoramas, "Equirectangular .hdr/.exr files or folders")
      ->required();
  ev->add_option("--out", eval->out, "Output folder")->required();
  ev->add_option("--fov", eval->fovDegrees, "Horizontal field of view, degrees (default 60)")
      ->check(inRange(1.0, 170.0, "degrees"));
  ev->add_option("--width", eval->width, "Camera width, pixels (default 320)")
      ->check(CLI::Range(8, kMaxEvalImageSize));
  ev->add_option("--height", eval->height, "Camera height, pixels (default 240)")
      ->check(CLI::Range(8, kMaxEvalImageSize));
  ev->add_option("--size", eval->size, "Cube face size, even (default 128)")
      ->check(CLI::Range(4, kMaxFaceSize));
  ev->add_option("--frames", eval->frames, "Frames per path (default 40)")
      ->check(CLI::Range(1, kMaxEvalFrames));
  // The camera paths stay within 0.5 m of the centre: the sphere must hold them.
  ev->add_option("--room-radius", eval->roomRadius,
                 "Radius of the sphere carrying the panorama, m (default 3)")
      ->check(inRange(1.0, 1e4, "m"));
  ev->add_option("--camera", eval->camera,
                 "Response the synthetic camera takes its frames with: srgb (standard camera: "
                 "linear x exposure, clipped at 1, sRGB-encoded; default) | srgb+knee | reinhard")
      ->check(CLI::IsMember({"srgb", "srgb+knee", "reinhard"}));
  ev->add_option("--response", eval->response,
                 "Response the estimators linearise with (default: the --camera one)")
      ->check(CLI::IsMember({"srgb", "srgb+knee", "reinhard"}));
  ev->callback([eval, &global] { runEval(*eval, global); });
}

}  // namespace geomr::cli
