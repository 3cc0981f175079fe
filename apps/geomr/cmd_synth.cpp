// geomr synth --out DIR [--frames N] [--seed S] [--no-noise] ...

#include <iostream>
#include <memory>

#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/synthetic_source.hpp"
#include "progress.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {
/// Most frames `geomr synth` writes: about 1 MB each at 640 x 480, 100 GB in all.
constexpr int kMaxFrames = 100000;

/// --seed: digits only (CLI11 reads "-1" into an unsigned integer as 2^64 - 1).
const CLI::Validator kSeed(
    [](std::string& text) -> std::string {
      if (!text.empty() && text.find_first_not_of("0123456789") == std::string::npos) return {};
      return "'" + text + "' is not an integer 0 to 2^64 - 1";
    },
    "0 to 2^64 - 1");
}  // namespace

void addSynthCommand(CLI::App& app, const GlobalArgs& global) {
  auto options = std::make_shared<SyntheticSourceOptions>();
  auto out = std::make_shared<std::string>();
  auto noNoise = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand(
      "synth",
      "Write a synthetic RGB-D sequence of a table scene (floor, walls, table, boxes, spheres) "
      "with Kinect v1 depth noise, in the 7-Scenes layout (frame-XXXXXX.color.png, .depth.png "
      "uint16 mm, .pose.txt camera-to-world, camera-intrinsics.txt) plus exact normals "
      "normals_XXXXXX.exr (float RGB = camera-frame x, y, z) and plane labels planes_XXXXXX.png "
      "(uint16, 0 = not on a plane). Deterministic for a seed. Every command taking a SOURCE "
      "reads the same frames without files from synth://table?seed=S&frames=N.");
  cmd->add_option("--out", *out, "Output folder")->required();
  cmd->add_option("--frames", options->frames, "Number of frames")
      ->capture_default_str()
      ->check(CLI::Range(1, kMaxFrames));
  cmd->add_option("--seed", options->seed, "Seed of the noise")
      ->capture_default_str()
      ->check(kSeed);
  cmd->add_option("--width", options->width, "Image width in pixels")
      ->capture_default_str()
      ->check(CLI::Range(16, 4096));
  cmd->add_option("--height", options->height, "Image height in pixels")
      ->capture_default_str()
      ->check(CLI::Range(16, 4096));
  cmd->add_option("--focal", options->focal, "Focal length in pixels")
      ->capture_default_str()
      ->check(inRange(1.0, 1e5, "pixels"));
  cmd->add_option("--distance", options->distance,
                  "Horizontal camera distance from the table centre (m), more than 0.3")
      ->capture_default_str()
      ->check(inRange(0.3, 100.0, "m"));
  cmd->add_option("--camera-height", options->cameraHeight,
                  "Camera height above the floor (m), above the table (more than 0.8)")
      ->capture_default_str()
      ->check(inRange(0.8, 100.0, "m"));
  cmd->add_option("--sweep", options->sweepDeg,
                  "Degrees of arc the camera sweeps around the table (0: static camera)")
      ->capture_default_str()
      ->check(inRange(-360.0, 360.0, "degrees"));
  cmd->add_flag("--no-noise", *noNoise, "Exact depth (no Kinect noise model)");
  cmd->callback([=, &global] {
    options->noise.enabled = !*noNoise;
    validateFlags("--distance, --camera-height", [&] { options->validate(); });
    const auto source = std::make_unique<SyntheticSource>(*options);
    Progress progress("synth", source->info().frameCount, global.quiet);
    writeSyntheticSequence(*source, *out, [&](std::size_t done) { progress.update(done); });
    progress.finish();
    if (!global.quiet)
      std::cerr << "synth: wrote " << options->frames << " frames to " << *out << "\n";
  });
}

}  // namespace geomr::cli
