#include "geomr/core/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "geomr/core/error.hpp"

namespace geomr {
namespace fs = std::filesystem;

std::string partialPath(const std::string& path) {
  const fs::path p(path);
  return (p.parent_path() / (p.stem().string() + "." + std::to_string(::getpid()) + ".partial" +
                             p.extension().string()))
      .string();
}

void commitPartial(const std::string& partial, const std::string& path) {
  std::error_code ec;
  fs::rename(partial, path, ec);
  if (ec) {
    const std::string why = ec.message();  // before remove() overwrites ec
    fs::remove(partial, ec);
    throw InputError("cannot rename '" + partial + "' to '" + path + "': " + why);
  }
}

namespace {

/// Writes all of `bytes` to the open descriptor `fd`, retrying short writes and EINTR; returns
/// 0 or the errno of the failed write.
int writeAll(int fd, std::string_view bytes) {
  const char* at = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, at, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    at += n;
    left -= static_cast<std::size_t>(n);
  }
  return 0;
}

}  // namespace

void writeFileAtomic(const std::string& path, std::string_view bytes) {
  const std::string partial = partialPath(path);
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw InputError("cannot write '" + path + "': " + std::strerror(errno));
  }
  int error = writeAll(fd, bytes);
  // close() reports errors of deferred writes (NFS, quotas).
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error != 0) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw InputError("cannot write '" + path + "': " + std::strerror(error));
  }
  commitPartial(partial, path);
}

}  // namespace geomr
