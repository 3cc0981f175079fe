#pragma once
// Usage errors of the command line (exit code 2, docs/design.md section 11): option values that
// do not parse or are out of range. Every such failure is a CLI::ParseError, which main() turns
// into exit 2 with one line on stderr:
//  - a range known before parsing is the option's check (inRange(), CLI::Range, CLI::IsMember):
//    --help shows it, and CLI11 refuses the value before the command runs;
//  - a range that depends on other options (truncation in voxels, levels that fit a size) is left
//    to the options struct's validate(), run through validateFlags(), which names the flags.
// Failures of what the options point at (files, data, devices) stay InputError (exit 1), and so
// does an option that parses but does not fit the data (checkFrameRange()).

#include <cmath>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"

namespace geomr::cli {

/// A number as the user would write it: 0.0001, 1e-05, 10 (no trailing zeros).
inline std::string shortNumber(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

/// A check that the value is a finite number in [lo, hi] (CLI::Range lets NaN through and
/// prints doubles with six decimals). `unit` (e.g. "m") follows the bounds in --help and in the
/// message: "--voxel: 1e-05 is out of range (expected 0.0001 to 10 m)".
inline CLI::Validator inRange(double lo, double hi, const std::string& unit = "") {
  const std::string range =
      shortNumber(lo) + " to " + shortNumber(hi) + (unit.empty() ? "" : " " + unit);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        double value = 0.0;
        if (!CLI::detail::lexical_cast(text, value) || !std::isfinite(value)) {
          return "'" + text + "' is not a finite number (expected " + range + ")";
        }
        if (value < lo || value > hi) return text + " is out of range (expected " + range + ")";
        return {};
      },
      "in [" + shortNumber(lo) + ", " + shortNumber(hi) + "]" + (unit.empty() ? "" : " " + unit));
}

/// Runs `validate` (an options struct's validate() on values the user gave with `flags`, e.g.
/// "--voxel, --trunc"); its PreconditionError becomes a usage error naming the flags.
template <typename Validate>
void validateFlags(const std::string& flags, Validate&& validate) {
  try {
    validate();
  } catch (const PreconditionError& e) {
    throw CLI::ValidationError(flags, e.what());
  }
}

/// A usage error about `flag`: "FLAG: MESSAGE", exit 2.
[[noreturn]] inline void usageError(const std::string& flag, const std::string& message) {
  throw CLI::ValidationError(flag, message);
}

/// Throws InputError (exit 1) naming --frames and `spec` when `read` starts past the end of a
/// source of known length (readFrames() takes that for a broken precondition).
inline void checkFrameRange(const SourceInfo& info, const ReadOptions& read,
                            const std::string& spec) {
  if (info.frameCount && read.first > 0 && read.first >= *info.frameCount) {
    throw InputError("--frames: frame " + std::to_string(read.first) +
                     " is out of range (source '" + spec + "' has " +
                     std::to_string(*info.frameCount) + " frames)");
  }
}

}  // namespace geomr::cli
