#include "report_meta.hpp"

#include <vector>

#include "geomr/core/error.hpp"

namespace geomr::cli {

namespace {

std::vector<std::string>& recordedArgs() {
  static std::vector<std::string> args;
  return args;
}

/// `word` as a POSIX shell reads it back: unchanged when safe, else in single quotes (a quote
/// inside as '\'').
std::string shellQuoted(const std::string& word) {
  const bool safe = !word.empty() && word.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789@%+=:,./_-") == std::string::npos;
  if (safe) return word;
  std::string out = "'";
  for (const char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

void recordCommandLine(int argc, const char* const* argv) {
  recordedArgs().assign(argv, argv + argc);
}

std::string commandLine() {
  std::string line;
  for (const std::string& arg : recordedArgs())
    line += (line.empty() ? "" : " ") + shellQuoted(arg);
  return line;
}

void addReportMeta(nlohmann::json& report) {
  if (!report.is_object()) {
    throw PreconditionError("addReportMeta: a report must be a JSON object, not " +
                            std::string(report.type_name()));
  }
  report["geomr_version"] = GEOMR_VERSION;
  report["command_line"] = commandLine();
}

}  // namespace geomr::cli
