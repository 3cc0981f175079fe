#pragma once
// A full disk for tests: RLIMIT_FSIZE makes a write beyond the limit fail with EFBIG, as a full
// disk fails with ENOSPC, without a small file system to mount.

#include <sys/resource.h>

#include <csignal>

namespace geomr::test {

/// Limits the size of files this process writes to `bytes` while in scope; SIGXFSZ (which the
/// kernel sends with EFBIG) is ignored meanwhile.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    ::getrlimit(RLIMIT_FSIZE, &mOld);
    mOldHandler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit limited = mOld;
    limited.rlim_cur = bytes;
    ::setrlimit(RLIMIT_FSIZE, &limited);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &mOld);
    std::signal(SIGXFSZ, mOldHandler);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;

 private:
  rlimit mOld{};
  void (*mOldHandler)(int) = nullptr;
};

}  // namespace geomr::test
