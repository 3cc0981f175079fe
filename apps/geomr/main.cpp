// geomr: one binary, one subcommand per job (docs/design.md section 11).

#include <iostream>

#include <CLI/CLI.hpp>

#include "allocator_tuning.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"

int main(int argc, char** argv) {
  geomr::tuneAllocatorForFrames();
  CLI::App app{"GeoMR: geometry-aware mixed reality with depth sensors", "geomr"};
  app.set_version_flag("--version", GEOMR_VERSION);
  app.require_subcommand(1);
  app.fallthrough();  // global flags may follow the subcommand
  geomr::cli::GlobalArgs global;
  app.add_flag("-q,--quiet", global.quiet, "No progress or warnings on stderr")
      ->configurable(false);
  geomr::cli::addInfoCommand(app, global);
  geomr::cli::addConditionCommand(app, global);
  geomr::cli::addSynthCommand(app, global);
  geomr::cli::addNormalsEvalCommand(app, global);
  geomr::cli::addDemoCommand(app, global);
  geomr::cli::addRenderCommand(app, global);
  geomr::cli::addIblCommand(app, global);
  geomr::cli::addEnvCommand(app, global);
  geomr::cli::addFuseCommand(app, global);
  geomr::cli::addTrackCommand(app, global);
  geomr::cli::addInpaintCommand(app, global);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help and --version exit 0, usage errors 2
  } catch (const geomr::Error& e) {
    std::cerr << "geomr: error: " << e.what() << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "geomr: internal error: " << e.what() << std::endl;
    return 2;
  }
  return 0;
}
