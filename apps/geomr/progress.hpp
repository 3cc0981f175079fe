#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <utility>

#include "geomr/core/stopwatch.hpp"

namespace geomr::cli {

/// Progress of a long run on stderr: a live line (frames done, rate, time left) on a terminal,
/// one line every `logEvery` frames otherwise, nothing when quiet.
class Progress {
 public:
  Progress(std::string label, std::optional<std::size_t> total, bool quiet,
           std::size_t logEvery = 50);
  ~Progress();
  void update(std::size_t done);
  /// Text appended to every line from now on (e.g. the current stage times).
  void setDetail(std::string detail) { mDetail = std::move(detail); }
  void finish();

 private:
  void print(bool final);

  std::string mLabel;
  std::string mDetail;
  std::optional<std::size_t> mTotal;
  bool mQuiet, mTty, mFinished = false, mPrinted = false;
  std::size_t mLogEvery, mDone = 0;
  Stopwatch mRun;         ///< since construction
  Stopwatch mSincePrint;  ///< since the last live line
};

}  // namespace geomr::cli
