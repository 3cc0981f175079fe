#pragma once
// Provenance of every JSON report and stats file GeoMR writes: which version wrote it and from
// which command line, so that a result can be traced and rerun.

#include <string>

#include <nlohmann/json.hpp>

namespace geomr::cli {

/// Remembers the process's command line for addReportMeta(); main() calls it once, first.
void recordCommandLine(int argc, const char* const* argv);

/// The recorded command line as one shell-quoted string: words of letters, digits and
/// `@%+=:,./_-` as they are, others in single quotes ("geomr fuse 'my seq' --out m.ply").
std::string commandLine();

/// Adds "geomr_version" (the version of this binary) and "command_line" (commandLine()) to the
/// JSON object `report`, replacing keys of those names. Throws PreconditionError when `report`
/// is not an object (a top-level array has no place for them).
void addReportMeta(nlohmann::json& report);

}  // namespace geomr::cli
