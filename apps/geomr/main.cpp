// geomr: one binary, one subcommand per job (docs/design.md section 11).

#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "allocator_tuning.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "report_meta.hpp"

namespace {

/// The exit codes of every subcommand (docs/design.md section 11, README "Exit codes").
enum ExitCode : int { kSuccess = 0, kInputError = 1, kUsageError = 2, kInternalError = 3 };

constexpr const char* kExitCodesFooter =
    "Exit codes: 0 success; 1 bad input (files, data, devices, output paths); 2 usage (unknown "
    "flags, values that do not parse or are out of range); 3 internal error (a bug: please "
    "report it).\n";

/// CLI11's usage message on one line (its default adds a second line pointing at --help),
/// pointing at the help of the subcommand being parsed: "(see 'geomr fuse --help')".
std::string usageMessage(const CLI::App* app, const CLI::Error& e) {
  std::string command = app->get_name();
  const auto parsed = [](const CLI::App* sub) { return sub->parsed(); };
  for (std::vector<const CLI::App*> subs = app->get_subcommands(parsed); !subs.empty();
       subs = subs.front()->get_subcommands(parsed)) {
    command += " " + subs.front()->get_name();
  }
  return "geomr: usage error: " + std::string(e.what()) + " (see '" + command + " --help')\n";
}

}  // namespace

int main(int argc, char** argv) {
  geomr::tuneAllocatorForFrames();
  geomr::cli::recordCommandLine(argc, argv);
  CLI::App app{"GeoMR: geometry-aware mixed reality with depth sensors", "geomr"};
  // Set before the subcommands are added: each copies its parent's footer and failure message.
  app.footer(kExitCodesFooter);
  app.failure_message(usageMessage);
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
  geomr::cli::addCalibrateCommand(app, global);
  geomr::cli::addLiveCommand(app, global);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version exit 0; unknown flags, unparsable or out-of-range values (the checks
    // of the options and cli::validateFlags() in the callbacks) are usage errors.
    return app.exit(e) == 0 ? kSuccess : kUsageError;
  } catch (const geomr::cli::ExitStatus& e) {  // a command that ended by a signal
    return e.code;
  } catch (const geomr::InputError& e) {  // FrameError too
    std::cerr << "geomr: error: " << e.what() << std::endl;
    return kInputError;
  } catch (const geomr::EnvironmentError& e) {
    std::cerr << "geomr: error: " << e.what() << std::endl;
    return kInputError;
  } catch (const std::exception& e) {
    // A PreconditionError here is a broken contract inside GeoMR: user-given options reach the
    // library through cli::validateFlags() (a usage error) or an option's check.
    std::cerr << "geomr: internal error: " << e.what() << std::endl;
    return kInternalError;
  } catch (...) {
    std::cerr << "geomr: internal error: an exception of unknown type" << std::endl;
    return kInternalError;
  }
  return kSuccess;
}
