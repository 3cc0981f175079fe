#pragma once
// The live loop of `geomr live` (docs/design.md section 12, "The live loop"): a capture thread
// that reads the source (paced at its recorded rate for --realtime) and hands frames to the
// processing loop through a one-slot mailbox, the stop signals, and the frame-budget statistics.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "geomr/core/rgbd_frame.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "geomr/sources/frame_source.hpp"

namespace geomr::cli {

using LiveClock = std::chrono::steady_clock;

/// A frame as the capture thread delivered it.
struct CapturedFrame {
  RgbdFrame frame;
  /// When it entered the mailbox (set by put(): after pacing, and in Lossless after the wait for
  /// the slot).
  LiveClock::time_point capturedAt;
};

/// How the mailbox treats a frame that arrives while the previous one is not yet taken.
enum class HandOff {
  Lossless,     ///< the capture waits until the loop has taken the previous frame
  LatestFrame,  ///< the waiting frame is replaced by the new one and counted as dropped
};

/// The one-slot mailbox between the capture thread and the processing loop: it never holds more
/// than one frame, so a slow loop costs dropped frames (LatestFrame) or a waiting capture
/// (Lossless), never a growing queue.
class FrameMailbox {
 public:
  explicit FrameMailbox(HandOff policy) : mPolicy(policy) {}

  /// Capture side: stamps frame.capturedAt as it enters the slot. Returns false when the mailbox
  /// was closed (the frame is discarded).
  bool put(CapturedFrame frame);
  /// Loop side: the waiting frame, or nullopt after `timeout` or when closed and empty. Rethrows
  /// the capture's error once the mailbox is closed and empty.
  std::optional<CapturedFrame> take(std::chrono::milliseconds timeout);
  /// No more frames. `error`: why the capture ended, rethrown by take() (may be null).
  void close(std::exception_ptr error = nullptr);
  /// Closed and empty: the loop is done.
  bool finished() const;
  std::size_t dropped() const;

 private:
  const HandOff mPolicy;
  mutable std::mutex mMutex;
  std::condition_variable mChanged;
  std::optional<CapturedFrame> mSlot;
  bool mClosed = false;
  std::exception_ptr mError;
  std::size_t mDropped = 0;
};

/// Options of a CaptureThread.
struct CaptureOptions {
  ReadOptions read;  ///< range and --skip-bad-frames
  HandOff handOff = HandOff::Lossless;
  /// Hand frame i out at the first frame's capture time plus (timestamp_i - timestamp_0) seconds
  /// (the recording's own rate); false: as fast as the source reads (live sensors pace
  /// themselves).
  bool paced = false;
};

/// Reads `source` on its own thread into a FrameMailbox until the range ends, the source ends or
/// fails, or stop() is called. `onSkip` (called on the capture thread) hears of each skipped
/// bad frame.
class CaptureThread {
 public:
  CaptureThread(FrameSource& source, const CaptureOptions& options,
                std::function<void(const FrameError&)> onSkip);
  ~CaptureThread();  ///< stops and joins
  CaptureThread(const CaptureThread&) = delete;
  CaptureThread& operator=(const CaptureThread&) = delete;

  FrameMailbox& mailbox() { return mMailbox; }
  void stop();
  std::size_t skipped() const { return mSkipped.load(); }

 private:
  void run(FrameSource& source, const CaptureOptions& options);
  /// Sleeps until `due` in short steps; false when stopped meanwhile.
  bool waitUntil(LiveClock::time_point due) const;

  FrameMailbox mMailbox;
  std::function<void(const FrameError&)> mOnSkip;
  std::atomic<bool> mStop{false};
  std::atomic<std::size_t> mSkipped{0};
  std::thread mThread;
};

/// The first SIGINT or SIGTERM sets a flag instead of killing the process (a second one kills
/// it), for as long as this object lives (the previous handlers come back after). One at a time.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  /// The signal received (SIGINT or SIGTERM), 0 while none.
  int received() const;
};

/// {"p50", "p95", "max"} of `samples` (nearest-rank percentiles), null when empty.
nlohmann::json percentiles(std::vector<double> samples);

/// The frame budget of a live session: per-stage milliseconds, geometry_ms and latency_ms per
/// processed frame; summarised over the frames after the warm-up.
class LiveStats {
 public:
  static constexpr std::size_t kWarmupFrames = 10;

  /// One processed frame: its pipeline timings and its capture-to-composite latency (ms).
  void add(const PipelineTimings& t, double latencyMs);
  std::size_t frames() const { return mFrames; }
  /// "conditioning 4.1 normals 6.0 ... ms (p50)": the current p50s, for the progress line.
  std::string progressText() const;
  /// The stats.json object of docs/design.md section 12: frames, dropped, warmup_frames, stages,
  /// geometry_ms, latency_ms; `rates` adds the every-N keys (e.g. "light_estimation_every").
  nlohmann::json toJson(std::size_t dropped, const nlohmann::json& rates) const;

 private:
  /// Samples of the frames after the warm-up (all frames when the session is shorter).
  std::vector<double> counted(const std::vector<double>& samples,
                              const std::vector<std::size_t>& frames) const;
  std::size_t warmup() const { return mFrames > kWarmupFrames ? kWarmupFrames : 0; }

  struct Series {
    std::vector<double> ms;
    std::vector<std::size_t> frame;  ///< 0-based processed-frame number of each sample
  };
  void record(const char* stage, const std::optional<double>& ms);

  std::map<std::string, Series> mStages;
  Series mGeometry, mLatency;
  std::size_t mFrames = 0;
};

}  // namespace geomr::cli
