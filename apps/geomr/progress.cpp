#include "progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace geomr::cli {

Progress::Progress(std::string label, std::optional<std::size_t> total, bool quiet,
                   std::size_t logEvery)
    : mLabel(std::move(label)),
      mTotal(total),
      mQuiet(quiet),
      mTty(::isatty(STDERR_FILENO) != 0),
      mLogEvery(logEvery == 0 ? 1 : logEvery) {}

Progress::~Progress() { finish(); }

void Progress::update(std::size_t done) {
  mDone = done;
  if (mQuiet) return;
  if (mTty) {
    if (mSincePrint.elapsedMs() > 100.0) {
      mSincePrint.restart();
      print(false);
    }
  } else if (done % mLogEvery == 0) {
    print(false);
  }
}

void Progress::finish() {
  if (mFinished) return;
  mFinished = true;
  if (mPrinted) print(true);  // a run too short to report stays silent
}

void Progress::print(bool final) {
  const double seconds = mRun.elapsedMs() / 1000.0;
  const double rate = seconds > 0 ? mDone / seconds : 0.0;
  mPrinted = true;
  char line[256];
  if (mTotal && *mTotal > 0) {
    const double left = rate > 0 ? (*mTotal - mDone) / rate : 0.0;
    std::snprintf(line, sizeof line, "%s: %zu/%zu frames, %.1f frames/s, %.0f s left",
                  mLabel.c_str(), mDone, *mTotal, rate, left);
  } else {
    std::snprintf(line, sizeof line, "%s: %zu frames, %.1f frames/s", mLabel.c_str(), mDone, rate);
  }
  const std::string detail = mDetail.empty() ? std::string() : ", " + mDetail;
  if (mTty) {
    std::fprintf(stderr, "\r\033[K%s%s%s", line, detail.c_str(), final ? "\n" : "");
  } else {
    std::fprintf(stderr, "%s%s\n", line, detail.c_str());
  }
  std::fflush(stderr);
}

}  // namespace geomr::cli
