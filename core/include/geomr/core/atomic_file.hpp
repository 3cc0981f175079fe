#pragma once

#include <string>
#include <string_view>

namespace geomr {

/// Atomic outputs (docs/design.md section 1, "Outputs"). Every file GeoMR writes goes first to a
/// temporary file beside its target, `name.<pid>.partial.ext`: in the same folder, so that the
/// final rename is atomic; with the target's extension last, so that encoders that choose the
/// format from the name (OpenCV, OpenVDB) still work; with the process id, so that two runs
/// writing into one folder never share a temporary file. The target is replaced only by a
/// complete file; a failed write removes the temporary file and leaves the target as it was.

/// The temporary path of a write of `path`: `dir/name.<pid>.partial.ext`.
std::string partialPath(const std::string& path);

/// Renames the complete temporary file `partial` over `path`. On failure removes `partial` and
/// throws InputError naming both paths with the operating system's reason.
void commitPartial(const std::string& partial, const std::string& path);

/// Writes `bytes` to `path` atomically: to partialPath(path), every write checked (a full disk
/// is an error, never a short file), then commitPartial(). Throws InputError naming `path` and
/// the operating system's reason when a write fails.
void writeFileAtomic(const std::string& path, std::string_view bytes);

}  // namespace geomr
