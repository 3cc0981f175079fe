// geomr_soak: memory and resource use over long runs (issue 20, item 5; docs/reliability.md,
// "Soak"). A benchmark program, not a test: it takes minutes.
//
//   geomr_soak [--frames N] [--render-frames M] [--width W --height H] [--out FILE.json]
//
// 1. Geometry: N frames of the synthetic source (synth://table, 640 x 480 by default) through
//    conditioning and plane-blended normals (MixedRealityPipeline without rendering) and
//    tracking + fusion (CameraTracker, poses estimated, not given). The resident set (VmRSS) and
//    its peak (VmHWM) and the open file descriptors are sampled every N/20 frames and reported at
//    1k, 5k and 10k frames. The streaming stages keep no per-frame state, so their memory must be
//    flat; the TSDF grows with the observed scene only (the synthetic camera sweeps one room).
// 2. Rendering: M frames at 320 x 240 through the whole pipeline with a shadowed sphere; the GL
//    objects alive (names for which glIsTexture, glIsBuffer, ... answer true) and the RSS at 100
//    and M frames: a renderer that leaked one texture per frame would show M of them.
// Prints one line per sample and writes the samples as JSON.

#include <dirent.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "geomr/core/atomic_file.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/fusion/camera_tracker.hpp"
#include "geomr/gl/gl.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "geomr/sources/frame_source.hpp"

namespace geomr {
namespace {

struct Args {
  int frames = 10000;
  int renderFrames = 1000;
  int width = 640, height = 480;
  std::string out = "soak.json";
};

Args parseArgs(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) throw PreconditionError("geomr_soak: " + flag + " needs a value");
    const std::string value = argv[++i];
    if (flag == "--frames") {
      a.frames = std::stoi(value);
    } else if (flag == "--render-frames") {
      a.renderFrames = std::stoi(value);
    } else if (flag == "--width") {
      a.width = std::stoi(value);
    } else if (flag == "--height") {
      a.height = std::stoi(value);
    } else if (flag == "--out") {
      a.out = value;
    } else {
      throw PreconditionError("geomr_soak: unknown flag " + flag);
    }
  }
  if (a.frames < 1 || a.renderFrames < 0) {
    throw PreconditionError("geomr_soak: --frames must be >= 1, --render-frames >= 0");
  }
  return a;
}

/// A field of /proc/self/status in kB ("VmRSS", "VmHWM").
long statusKb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::atol(line.c_str() + field.size() + 1);
  }
  return -1;
}

/// Open file descriptors of this process (entries of /proc/self/fd, without the one reading it).
int openDescriptors() {
  DIR* dir = ::opendir("/proc/self/fd");
  if (!dir) return -1;
  int n = 0;
  while (const dirent* e = ::readdir(dir)) {
    if (e->d_name[0] != '.') ++n;
  }
  ::closedir(dir);
  return n - 1;
}

/// GL object names alive in the current context, counted by asking GL about each name up to
/// `maxName` (names are small integers handed out in order): what leaks, whoever created it.
nlohmann::json glObjectsAlive(GLuint maxName = 20000) {
  int textures = 0, buffers = 0, framebuffers = 0, renderbuffers = 0, programs = 0, shaders = 0,
      vertexArrays = 0, queries = 0;
  for (GLuint n = 1; n <= maxName; ++n) {
    textures += glIsTexture(n);
    buffers += glIsBuffer(n);
    framebuffers += glIsFramebuffer(n);
    renderbuffers += glIsRenderbuffer(n);
    programs += glIsProgram(n);
    shaders += glIsShader(n);
    vertexArrays += glIsVertexArray(n);
    queries += glIsQuery(n);
  }
  return {{"textures", textures},           {"buffers", buffers},   {"framebuffers", framebuffers},
          {"renderbuffers", renderbuffers}, {"programs", programs}, {"shaders", shaders},
          {"vertex_arrays", vertexArrays},  {"queries", queries}};
}

nlohmann::json memorySample(int frame, double seconds) {
  return {{"frame", frame},
          {"rss_mb", statusKb("VmRSS") / 1024.0},
          {"peak_rss_mb", statusKb("VmHWM") / 1024.0},
          {"open_fds", openDescriptors()},
          {"seconds", seconds}};
}

std::string synthSpec(int frames, int width, int height) {
  std::ostringstream s;
  s << "synth://table?frames=" << frames << "&width=" << width << "&height=" << height;
  return s.str();
}

/// Part 1: conditioning, normals, tracking and fusion over `a.frames` synthetic frames.
nlohmann::json soakGeometry(const Args& a, GlContext& context) {
  const auto source = openSource(synthSpec(a.frames, a.width, a.height));
  MixedRealityPipelineOptions options;
  options.stages.render = false;
  options.stages.lightEstimation = false;
  MixedRealityPipeline pipeline(context, options);
  CameraTracker tracker;
  nlohmann::json samples = nlohmann::json::array();
  const int every = std::max(1, a.frames / 20);
  std::size_t lost = 0;
  const Stopwatch clock;
  for (int i = 0; i < a.frames; ++i) {
    RgbdFrame frame = source->read(static_cast<std::size_t>(i));
    pipeline.process(frame);
    frame.cameraToWorld.reset();  // poses are estimated, as for a live sensor
    lost += tracker.track(frame).lost ? 1 : 0;
    const int done = i + 1;
    if (done % every == 0 || done == 1000 || done == 5000 || done == a.frames) {
      nlohmann::json s = memorySample(done, clock.elapsedMs() / 1000.0);
      s["lost_frames"] = lost;
      std::cout << "geometry " << s.dump() << std::endl;
      samples.push_back(std::move(s));
    }
  }
  return samples;
}

/// Part 2: the whole pipeline with rendering over `a.renderFrames` frames at 320 x 240.
nlohmann::json soakRendering(const Args& a, GlContext& context) {
  const auto source = openSource(synthSpec(a.renderFrames, 320, 240));
  MixedRealityScene scene;
  SceneObject sphere;
  sphere.name = "sphere";
  sphere.mesh = std::make_shared<const Mesh>(makeSphere(0.1f));
  sphere.objectToWorld.block<3, 1>(0, 3) = Eigen::Vector3f(0.0f, -0.85f, 0.0f);  // on the table
  scene.scene.objects.push_back(sphere);
  Light sun;
  sun.direction = Eigen::Vector3f(0.3f, 1.0f, 0.4f).normalized();
  scene.scene.lights.push_back(sun);
  MixedRealityPipeline pipeline(context, {}, scene);
  nlohmann::json samples = nlohmann::json::array();
  const Stopwatch clock;
  for (int i = 0; i < a.renderFrames; ++i) {
    pipeline.process(source->read(static_cast<std::size_t>(i)));
    const int done = i + 1;
    if (done == 1 || done % 100 == 0 || done == a.renderFrames) {
      nlohmann::json s = memorySample(done, clock.elapsedMs() / 1000.0);
      s["gl_objects"] = glObjectsAlive();
      std::cout << "render " << s.dump() << std::endl;
      samples.push_back(std::move(s));
    }
  }
  return samples;
}

}  // namespace
}  // namespace geomr

int main(int argc, char** argv) {
  try {
    const geomr::Args a = geomr::parseArgs(argc, argv);
    double load[3] = {0, 0, 0};
    ::getloadavg(load, 3);
    geomr::GlContext context;
    nlohmann::json report = {
        {"frames", a.frames},
        {"render_frames", a.renderFrames},
        {"size", {a.width, a.height}},
        {"load_average_at_start", {load[0], load[1], load[2]}},
        {"gl_renderer", context.renderer()},
    };
    report["geometry"] = geomr::soakGeometry(a, context);
    if (a.renderFrames > 0) report["render"] = geomr::soakRendering(a, context);
    geomr::writeFileAtomic(a.out, report.dump(2) + "\n");
    std::cout << "geomr_soak: wrote " << a.out << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "geomr_soak: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
