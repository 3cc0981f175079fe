#pragma once
// The one wall-clock timer of GeoMR (steady clock, milliseconds).

#include <chrono>

namespace geomr {

/// Measures wall time from construction (or the last restart()).
class Stopwatch {
 public:
  using Clock = std::chrono::steady_clock;

  Stopwatch() : mStart(Clock::now()) {}
  /// Milliseconds since construction or the last restart().
  double elapsedMs() const {
    return std::chrono::duration<double, std::milli>(Clock::now() - mStart).count();
  }
  /// Restarts the clock.
  void restart() { mStart = Clock::now(); }
  /// Milliseconds since the last start, then restarts: one call per stage of a sequence.
  double lapMs() {
    const Clock::time_point now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - mStart).count();
    mStart = now;
    return ms;
  }

 private:
  Clock::time_point mStart;
};

}  // namespace geomr
