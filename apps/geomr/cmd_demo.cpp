// geomr demo [--out DIR]: the furthest pipeline that exists, on the data bundled in the repository:
// sources, depth conditioning, and the mixed-reality renderer over the 7-Scenes sequence.

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>

#include <opencv2/imgproc.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/normals/plane_detection.hpp"
#include "render_run.hpp"
#include "scene_file.hpp"
#include "visualize.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;

struct DemoArgs {
  std::string out = "geomr-demo";
  std::string data;
  std::optional<double> fps;  ///< of demo.mp4; unset: the sequence's rate
};

/// The mixed-reality scene of the demo over the bundled 7-Scenes sequence (world frame = its pose
/// frame). Positions were authored on the table as measured by hand in frame 0 (kAuthoredTable);
/// runDemo moves them onto the table that plane detection finds in frame 0, keeping each
/// object's height above it (BALL, TORUS, ELEVATION, TABLE_NORMAL and KEY_LIGHT are filled in).
constexpr const char* kDemoScene =
    R"(# geomr demo: a mirror ball and a glossy torus on the detected kitchen table and a mound raised
# out of the table's own surface, lit by the main light estimated from the RGB-D frames and a key
# light at 45 degrees that casts long shadows across the table; the ball reflects the camera
# image. Edit and re-run with
#   geomr render scene.yaml --out render --video render/demo.mp4 --aov
source: SOURCE
objects:
  - name: mirror_ball
    mesh: sphere
    radius: 0.08
    position: BALL
    material: {base_color: [0.95, 0.95, 0.95], roughness: 0.08, metalness: 1.0}
  - name: glossy_torus          # behind the mug: the mug hides part of it
    mesh: torus
    major_radius: 0.09
    minor_radius: 0.03
    position: TORUS
    rotation: [28, 0, 0]        # object up (-y) onto the table normal
    material: {base_color: [0.8, 0.12, 0.05], roughness: 0.25, reflectance: 0.6}
real_surfaces:
  default: {roughness: 0.8, reflectance: 0.5, metalness: 0.0, mode: shadow_only}
lights:
  - {type: estimated, intensity: 1.0, shadows: true}
  - {type: directional, direction: KEY_LIGHT, intensity: 2.0, shadows: true}   # key light
manipulations:               # a virtual elevation of the real table: displaced, shaded, shadowing
  - {shape: bump, position: ELEVATION, normal: TABLE_NORMAL, radius: 0.12, height: 0.08}
environment: {type: camera}   # or {type: estimated, method: stitch+lut, size: 64, every: 4}
render: {exposure: 1.0, fxaa: true, shadow_map_size: 2048, pcf_radius: 1}
)";

/// The table the demo positions were authored on (world frame, measured by hand in frame 0).
const Eigen::Vector3d kAuthoredTablePoint(-0.477, 0.075, 1.629);
const Eigen::Vector3d kAuthoredTableNormal = Eigen::Vector3d(0.0275, -0.8832, -0.4681).normalized();
const Eigen::Vector3d kAuthoredBall(-0.4357, -0.0392, 1.6766),
    kAuthoredTorus(-0.7477, -0.2052, 2.0781), kAuthoredElevation(-0.8219, 0.0262, 1.7015);
/// In-plane direction the key light travels along (away from the camera and to its right in
/// frame 0): it lights the objects' fronts, and their shadows fall across the visible table.
const Eigen::Vector3d kAuthoredKeyLightAlong(0.506, -0.388, 0.770);

/// A plane in the world frame: dot(normal, p) + offset = 0, normal up (towards the camera side).
struct WorldPlane {
  Eigen::Vector3d normal = kAuthoredTableNormal;
  double offset = -kAuthoredTableNormal.dot(kAuthoredTablePoint);
  bool detected = false;
  std::size_t inliers = 0;
};

/// The table in frame 0 of `source`: of the detected planes whose normal is within 15 degrees of
/// the authored table normal, the one nearest the authored table point. Falls back to the
/// authored plane (detected = false) when none qualifies.
WorldPlane detectTable(const std::string& source) {
  const RgbdFrame frame = openSource(source)->read(0);
  const ConditionedFrame c = DepthConditioner().process(frame);
  const PlaneDetection planes = detectPlanes(c.depth, c.intrinsics);
  WorldPlane best;
  double bestDistance = 0.10;  // metres: farther than this from the authored table is not it
  for (const Plane& p : planes.planes) {
    const Plane w = p.transformed(c.cameraToWorld.value_or(RigidTransform::identity()));
    const Eigen::Vector3d& n = w.normal;
    if (n.dot(kAuthoredTableNormal) < std::cos(15.0 * 3.14159265358979323846 / 180.0)) continue;
    const double distance = std::abs(n.dot(kAuthoredTablePoint) + w.offset);
    if (distance < bestDistance) {
      bestDistance = distance;
      best = {n, w.offset, true, p.inliers};
    }
  }
  return best;
}

/// `authored` moved from the authored table onto `table`, at the same height above it.
Eigen::Vector3d onTable(const Eigen::Vector3d& authored, const WorldPlane& table) {
  const double height = kAuthoredTableNormal.dot(authored - kAuthoredTablePoint);
  const Eigen::Vector3d foot = authored - height * kAuthoredTableNormal;
  const Eigen::Vector3d onPlane = foot - (table.normal.dot(foot) + table.offset) * table.normal;
  return onPlane + height * table.normal;
}

/// Direction of travel of the key light: 45 degrees off `table`'s normal, down onto it.
Eigen::Vector3d keyLightDirection(const WorldPlane& table) {
  const Eigen::Vector3d along =
      kAuthoredKeyLightAlong - kAuthoredKeyLightAlong.dot(table.normal) * table.normal;
  return (along.normalized() - table.normal).normalized();
}

std::string yamlVector(const Eigen::Vector3d& v) {
  char text[96];
  std::snprintf(text, sizeof text, "[%.4f, %.4f, %.4f]", v.x(), v.y(), v.z());
  return text;
}

void replaceAll(std::string& text, const std::string& key, const std::string& value) {
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at)) {
    text.replace(at, key.size(), value);
    at += value.size();
  }
}

void writeIndex(const fs::path& out, const nlohmann::json& stats) {
  std::string html =
      "<!doctype html><html><head><meta charset=\"utf-8\"><title>geomr demo</title>"
      "<style>body{font-family:sans-serif;margin:2em;max-width:1400px}img{max-width:32%;"
      "margin:2px}</style></head><body><h1>geomr demo</h1>"
      "<p>Mixed reality over the bundled 7-Scenes kitchen: a mirror ball and a glossy torus on "
      "the table (occluded by the mug), shadows from the main light estimated from RGB-D and a "
      "key light, a mound raised out of the table's own surface. Scene file: <a "
      "href=\"scene.yaml\">scene.yaml</a>.</p>"
      "<video src=\"render/demo.mp4\" controls width=\"640\"></video><h2>Frames</h2>";
  const std::size_t frames = stats.value("frames", 0);
  char name[64];
  for (std::size_t i = 0; i < frames; ++i) {
    std::snprintf(name, sizeof name, "render/frame_%06zu.png", i);
    html += "<a href=\"" + std::string(name) + "\"><img src=\"" + name + "\"></a>";
  }
  html += "<h2>Frame 0: G-Buffer and masks</h2>";
  for (const char* aov : {"virtual_mask", "shadow", "normal", "albedo", "depth"}) {
    html += "<a href=\"render/aov/" + std::string(aov) + "_000000.png\"><img src=\"render/aov/" +
            aov + "_000000.png\" title=\"" + aov + "\"></a>";
  }
  html +=
      "<h2>Timings</h2><pre>" + stats["gpu_ms_mean"].dump(2) + "\n" + stats["cpu_ms_mean"].dump(2) +
      "</pre><p>Renderer: " + stats["renderer"].get<std::string>() +
      ". <a href=\"render/stats.json\">stats.json</a></p><h2>Sources and conditioning</h2>"
      "<img src=\"contact_sheet.png\" style=\"max-width:100%\"><p><a href=\"sources.json\">"
      "sources.json</a> <a href=\"conditioning.json\">conditioning.json</a></p></body></html>\n";
  writeTextAtomic((out / "index.html").string(), html);
}

/// Bundled sources, relative to the data folder, and how many frames of each go on the sheet.
struct DemoSource {
  const char* path;
  std::size_t sheetFrames;
};
constexpr DemoSource kDemoSources[] = {{"rgbd/7scenes-redkitchen", 4},
                                       {"rgbd/oni/kinect-v1-12frames.oni", 2},
                                       {"rgbd/single/tum", 1},
                                       {"rgbd/single/nyu", 1},
                                       {"rgbd/single/sun", 1}};

/// Reads every bundled source: sources.json entries, and frames for the contact sheet.
nlohmann::json reportSources(const std::string& data, std::vector<ContactTile>& tiles, bool quiet) {
  nlohmann::json report = nlohmann::json::array();
  for (const auto& demo : kDemoSources) {
    const std::string spec = (fs::path(data) / demo.path).string();
    std::unique_ptr<FrameSource> source = openSource(spec);
    nlohmann::json j = toJson(source->info());
    const std::size_t count = source->info().frameCount.value_or(demo.sheetFrames);
    const std::size_t step = std::max<std::size_t>(1, count / demo.sheetFrames);
    double validSum = 0.0;
    std::size_t read = 0;
    readFrames(*source, ReadOptions{}, [&](const RgbdFrame& frame) {
      validSum += frame.validDepthFraction();
      ++read;
      if (frame.index % step == 0 && frame.index / step < demo.sheetFrames) {
        const std::string caption = source->info().format + " #" + std::to_string(frame.index);
        tiles.push_back({frame.color, caption + " colour"});
        tiles.push_back({colorizeDepth(frame.depth, 0.4f, 5.0f), caption + " depth"});
      }
      return true;
    });
    j["frames_read"] = read;
    j["valid_depth_fraction"] = read ? validSum / read : 0.0;
    if (!quiet) {
      std::cerr << "demo: " << source->info().format << " '" << demo.path << "': " << read
                << " frames, "
                << static_cast<int>(100.0 * validSum / std::max<std::size_t>(read, 1))
                << " % valid depth\n";
    }
    report.push_back(std::move(j));
  }
  return report;
}

/// Depth conditioning (docs/design.md section 3) of a registered sequence and the unregistered,
/// distorted NYU frame, and whether mapping lines depth edges up with colour edges there:
/// conditioning.json entries, and the first conditioned frames for the contact sheet.
nlohmann::json reportConditioning(const std::string& data, std::vector<ContactTile>& tiles,
                                  bool quiet) {
  nlohmann::json conditioning = nlohmann::json::array();
  for (const char* path : {"rgbd/7scenes-redkitchen", "rgbd/single/nyu"}) {
    std::unique_ptr<FrameSource> source = openSource((fs::path(data) / path).string());
    DepthConditioner conditioner;
    ConditioningTimings sum;
    std::size_t frames = 0;
    readFrames(*source, ReadOptions{}, [&](const RgbdFrame& frame) {
      const ConditionedFrame c = conditioner.process(frame);
      if (frames == 0) {
        const std::string caption = source->info().format + " #0 conditioned";
        tiles.push_back({colorizeDepth(c.depth, 0.4f, 5.0f), caption + " depth"});
        cv::Mat validity;
        cv::cvtColor(c.validity(), validity, cv::COLOR_GRAY2RGB);
        tiles.push_back({validity, caption + " valid/filled"});
      }
      sum += c.timings;
      ++frames;
      return true;
    });
    const ConditioningTimings mean = sum / static_cast<double>(frames);
    conditioning.push_back({{"source", path},
                            {"frames", frames},
                            {"crop", toJson(*conditioner.crop())},
                            {"ms_per_frame", toJson(mean)}});
    if (!quiet) {
      std::cerr << "demo: conditioned " << frames << " frames of '" << path << "', " << mean.totalMs
                << " ms per frame\n";
    }
  }
  const RgbdFrame nyu = openSource((fs::path(data) / "rgbd/single/nyu").string())->read(0);
  const EdgeAlignment before = measureEdgeAlignment(nyu.depth, nyu.color);
  const EdgeAlignment after = measureEdgeAlignment(
      mapDepthToColor(nyu.depth, nyu.depthIntrinsics, nyu.colorIntrinsics, nyu.depthToColor).depth,
      nyu.color);
  conditioning.push_back(
      {{"source", "rgbd/single/nyu"},
       {"edge_alignment_px",
        {{"unmapped", before.meanDistancePx}, {"mapped", after.meanDistancePx}}}});
  if (!quiet) {
    std::cerr << "demo: NYU depth-to-colour-edge distance " << before.meanDistancePx
              << " px unmapped, " << after.meanDistancePx << " px mapped\n";
  }
  return conditioning;
}

/// Mixed reality (docs/design.md sections 6, 7): the demo scene, moved onto the detected table,
/// written to OUT/scene.yaml and rendered over the 7-Scenes sequence into OUT/render.
void renderDemoScene(const DemoArgs& args, const std::string& data, const GlobalArgs& global) {
  std::string sceneText = kDemoScene;
  const std::string sourcePath = (fs::path(data) / "rgbd/7scenes-redkitchen").string();
  const WorldPlane table = detectTable(sourcePath);
  replaceAll(sceneText, "SOURCE", "'" + sourcePath + "'");
  replaceAll(sceneText, "TABLE_NORMAL", yamlVector(table.normal));
  replaceAll(sceneText, "KEY_LIGHT", yamlVector(keyLightDirection(table)));
  replaceAll(sceneText, "BALL", yamlVector(onTable(kAuthoredBall, table)));
  replaceAll(sceneText, "TORUS", yamlVector(onTable(kAuthoredTorus, table)));
  replaceAll(sceneText, "ELEVATION", yamlVector(onTable(kAuthoredElevation, table)));
  if (!global.quiet) {
    std::cerr << "demo: table " << (table.detected ? "detected" : "NOT detected (authored plane)")
              << ", normal " << yamlVector(table.normal) << ", " << table.inliers << " pixels\n";
  }
  const fs::path scenePath = fs::path(args.out) / "scene.yaml";
  writeTextAtomic(scenePath.string(), sceneText);
  RenderRunOptions run;
  run.out = (fs::path(args.out) / "render").string();
  run.video = (fs::path(args.out) / "render" / "demo.mp4").string();
  run.aov = true;
  run.fps = args.fps;
  run.stats = (fs::path(args.out) / "render" / "stats.json").string();
  fs::create_directories(run.out);
  const nlohmann::json stats = runRender(readSceneFile(scenePath.string()), run, global);
  writeIndex(args.out, stats);
  std::cout << "wrote " << run.out << "/frame_*.png\nwrote " << run.video << "\nwrote "
            << (fs::path(args.out) / "index.html").string() << "\n";
}

void runDemo(const DemoArgs& args, const GlobalArgs& global) {
  const std::string data = args.data.empty() ? bundledDataDir() : args.data;
  fs::create_directories(args.out);
  std::vector<ContactTile> tiles;
  const nlohmann::json report = reportSources(data, tiles, global.quiet);
  const nlohmann::json conditioning = reportConditioning(data, tiles, global.quiet);
  writeTextAtomic((fs::path(args.out) / "conditioning.json").string(), conditioning.dump(2) + "\n");
  const std::string sheet = (fs::path(args.out) / "contact_sheet.png").string();
  writeImageAtomic(sheet, makeContactSheet(tiles, 6, 256));
  const std::string json = (fs::path(args.out) / "sources.json").string();
  writeTextAtomic(json, report.dump(2) + "\n");
  std::cout << "wrote " << sheet << "\nwrote " << json << "\nwrote "
            << (fs::path(args.out) / "conditioning.json").string() << "\n";
  renderDemoScene(args, data, global);
}

}  // namespace

void addDemoCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* cmd = app.add_subcommand(
      "demo", "Run the pipeline on the data bundled in the repository (no arguments needed)");
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_option("--data", args->data, "Bundled data folder (default: the repository's data/)");
  addFpsOption(*cmd, args->fps);
  cmd->callback([args, &global] { runDemo(*args, global); });
}

}  // namespace geomr::cli
