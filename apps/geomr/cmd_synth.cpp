// geomr synth --out DIR [--frames N] [--seed S] [--no-noise] ...

#include <iostream>
#include <memory>

#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/synthetic_source.hpp"
#include "progress.hpp"

namespace geomr::cli {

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
  cmd->add_option("--frames", options->frames, "Number of frames")->capture_default_str();
  cmd->add_option("--seed", options->seed, "Seed of the noise")->capture_default_str();
  cmd->add_option("--width", options->width, "Image width in pixels")->capture_default_str();
  cmd->add_option("--height", options->height, "Image height in pixels")->capture_default_str();
  cmd->add_option("--focal", options->focal, "Focal length in pixels")->capture_default_str();
  cmd->add_option("--distance", options->distance,
                  "Horizontal camera distance from the table centre (m)")
      ->capture_default_str();
  cmd->add_option("--camera-height", options->cameraHeight, "Camera height above the floor (m)")
      ->capture_default_str();
  cmd->add_option("--sweep", options->sweepDeg,
                  "Degrees of arc the camera sweeps around the table (0: static camera)")
      ->capture_default_str();
  cmd->add_flag("--no-noise", *noNoise, "Exact depth (no Kinect noise model)");
  cmd->callback([=, &global] {
    options->noise.enabled = !*noNoise;
    std::unique_ptr<SyntheticSource> source;
    try {
      source = std::make_unique<SyntheticSource>(*options);
    } catch (const PreconditionError& e) {
      throw InputError(e.what());  // the options came from the command line
    }
    Progress progress("synth", source->info().frameCount, global.quiet);
    writeSyntheticSequence(*source, *out, [&](std::size_t done) { progress.update(done); });
    progress.finish();
    if (!global.quiet)
      std::cerr << "synth: wrote " << options->frames << " frames to " << *out << "\n";
  });
}

}  // namespace geomr::cli
