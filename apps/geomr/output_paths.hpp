#pragma once
// Output paths are checked before the work starts (docs/design.md section 11): a run that would
// fail to write its result after minutes of fusing or tracking fails at once instead, before it
// has written anything.

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <initializer_list>
#include <string>
#include <utility>

#include "geomr/core/error.hpp"

namespace geomr::cli {

/// Throws InputError naming `flag` unless a file can be written at `path`: its folder exists and
/// is writable, and `path` is not a folder. An empty `path` (an optional output not asked for)
/// passes.
inline void checkOutputFile(const std::string& flag, const std::string& path) {
  if (path.empty()) return;
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    throw InputError(flag + " '" + path + "' is a folder; expected a file name");
  }
  const fs::path parent = fs::path(path).parent_path();
  const std::string dir = parent.empty() ? std::string(".") : parent.string();
  if (!fs::is_directory(dir, ec)) {
    throw InputError(flag + " '" + path + "': folder '" + dir + "' does not exist");
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    throw InputError(flag + " '" + path + "': folder '" + dir +
                     "' is not writable: " + std::strerror(errno));
  }
}

/// checkOutputFile() of each {flag, path}.
inline void checkOutputFiles(
    std::initializer_list<std::pair<const char*, const std::string&>> outputs) {
  for (const auto& [flag, path] : outputs) checkOutputFile(flag, path);
}

}  // namespace geomr::cli
