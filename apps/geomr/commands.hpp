#pragma once

#include <CLI/CLI.hpp>

namespace geomr::cli {

/// Global flags every subcommand sees.
struct GlobalArgs {
  bool quiet = false;
};

/// Thrown by a command that completed its work but must end the process with `code`, e.g. 130
/// after SIGINT (the shell's 128 + signal convention): main() returns it after the stack has
/// unwound, so every output is closed first.
struct ExitStatus {
  int code;
};

// Each registers one subcommand; its callback throws geomr::Error on failure.
void addInfoCommand(CLI::App& app, const GlobalArgs& global);
void addDemoCommand(CLI::App& app, const GlobalArgs& global);
void addConditionCommand(CLI::App& app, const GlobalArgs& global);
void addSynthCommand(CLI::App& app, const GlobalArgs& global);
void addNormalsEvalCommand(CLI::App& app, const GlobalArgs& global);
void addIblCommand(CLI::App& app, const GlobalArgs& global);
void addEnvCommand(CLI::App& app, const GlobalArgs& global);  // env and env-eval
void addRenderCommand(CLI::App& app, const GlobalArgs& global);
void addFuseCommand(CLI::App& app, const GlobalArgs& global);
void addTrackCommand(CLI::App& app, const GlobalArgs& global);
void addInpaintCommand(CLI::App& app, const GlobalArgs& global);
void addCalibrateCommand(CLI::App& app, const GlobalArgs& global);
void addLiveCommand(CLI::App& app, const GlobalArgs& global);

}  // namespace geomr::cli
