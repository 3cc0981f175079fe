#pragma once
// The bytes of a mesh file, read once by the readers of mesh_io.cpp and ply.cpp.

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "geomr/core/error.hpp"

namespace geomr {

/// The whole content of the regular file `path`; throws InputError "WHAT: ..." naming `what`
/// (e.g. "PLY file 'a.ply'") when it does not exist, is no file or cannot be read.
inline std::string readFileBytes(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(what + ": does not exist or is not a file");
  }
  std::ifstream in(path, std::ios::binary);
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.is_open() || in.bad()) throw InputError(what + ": cannot be read");
  return data;
}

}  // namespace geomr
