#include "live_loop.hpp"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>

namespace geomr::cli {

bool FrameMailbox::put(CapturedFrame frame) {
  std::unique_lock<std::mutex> lock(mMutex);
  if (mPolicy == HandOff::Lossless) {
    mChanged.wait(lock, [&] { return mClosed || !mSlot; });
  } else if (mSlot) {
    ++mDropped;  // stale: the loop never saw it
  }
  if (mClosed) return false;
  frame.capturedAt = LiveClock::now();
  mSlot = std::move(frame);
  mChanged.notify_all();
  return true;
}

std::optional<CapturedFrame> FrameMailbox::take(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mMutex);
  mChanged.wait_for(lock, timeout, [&] { return mClosed || mSlot; });
  if (!mSlot) {
    if (mClosed && mError) std::rethrow_exception(std::exchange(mError, nullptr));
    return std::nullopt;
  }
  std::optional<CapturedFrame> frame = std::move(mSlot);
  mSlot.reset();
  mChanged.notify_all();
  return frame;
}

void FrameMailbox::close(std::exception_ptr error) {
  std::lock_guard<std::mutex> lock(mMutex);
  mClosed = true;
  if (error) mError = error;
  mChanged.notify_all();
}

bool FrameMailbox::finished() const {
  std::lock_guard<std::mutex> lock(mMutex);
  return mClosed && !mSlot && !mError;
}

std::size_t FrameMailbox::dropped() const {
  std::lock_guard<std::mutex> lock(mMutex);
  return mDropped;
}

CaptureThread::CaptureThread(FrameSource& source, const CaptureOptions& options,
                             std::function<void(const FrameError&)> onSkip)
    : mMailbox(options.handOff), mOnSkip(std::move(onSkip)) {
  mThread = std::thread([this, &source, options] { run(source, options); });
}

CaptureThread::~CaptureThread() {
  stop();
  mThread.join();
}

void CaptureThread::stop() {
  mStop = true;
  mMailbox.close();
}

bool CaptureThread::waitUntil(LiveClock::time_point due) const {
  constexpr std::chrono::milliseconds kStep(20);  // how soon stop() is noticed while pacing
  for (auto now = LiveClock::now(); now < due; now = LiveClock::now()) {
    if (mStop) return false;
    std::this_thread::sleep_for(std::min<LiveClock::duration>(due - now, kStep));
  }
  return !mStop;
}

void CaptureThread::run(FrameSource& source, const CaptureOptions& options) {
  std::optional<double> firstTimestamp;
  LiveClock::time_point start, lastDue;
  const auto visit = [&](const RgbdFrame& frame) {
    if (mStop) return false;
    if (options.paced) {
      if (!firstTimestamp) {
        firstTimestamp = frame.timestamp;
        start = lastDue = LiveClock::now();
      }
      // Timestamps that go backwards (a broken recording) never make a frame earlier than the
      // one before.
      const auto offset = std::chrono::duration_cast<LiveClock::duration>(
          std::chrono::duration<double>(std::max(0.0, frame.timestamp - *firstTimestamp)));
      lastDue = std::max(lastDue, start + offset);
      if (!waitUntil(lastDue)) return false;
    }
    return mMailbox.put({frame, {}});
  };
  const auto skip = [&](const FrameError& e) {
    ++mSkipped;
    if (mOnSkip) mOnSkip(e);
  };
  try {
    readFrames(source, options.read, visit, skip);
    mMailbox.close();
  } catch (...) {
    mMailbox.close(std::current_exception());
  }
}

namespace {

/// The stages of stats.json, in pipeline order.
constexpr const char* kStages[] = {"conditioning",     "normals",     "tracking", "fusion",
                                   "light_estimation", "environment", "render"};

std::atomic<int> gStopSignal{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free flag");

/// The first SIGINT or SIGTERM asks the loop to stop; the default action comes back for that
/// signal, so that a second one (a user who does not want to wait) ends the process at once.
extern "C" void onStopSignal(int signal) {
  gStopSignal.store(signal);
  std::signal(signal, SIG_DFL);  // async-signal-safe (POSIX)
}

using Handler = void (*)(int);
Handler gPreviousInt = SIG_DFL;
Handler gPreviousTerm = SIG_DFL;

}  // namespace

StopSignals::StopSignals() {
  gStopSignal = 0;
  gPreviousInt = std::signal(SIGINT, onStopSignal);
  gPreviousTerm = std::signal(SIGTERM, onStopSignal);
}

StopSignals::~StopSignals() {
  std::signal(SIGINT, gPreviousInt);
  std::signal(SIGTERM, gPreviousTerm);
}

int StopSignals::received() const { return gStopSignal.load(); }

nlohmann::json percentiles(std::vector<double> samples) {
  if (samples.empty()) return nullptr;
  std::sort(samples.begin(), samples.end());
  // Nearest rank: the smallest sample with at least p % of the samples at or below it.
  const auto rank = [&](double p) {
    const auto k = static_cast<std::size_t>(std::ceil(p / 100.0 * samples.size()));
    return samples[std::max<std::size_t>(k, 1) - 1];
  };
  return {{"p50", rank(50.0)}, {"p95", rank(95.0)}, {"max", samples.back()}};
}

void LiveStats::record(const char* stage, const std::optional<double>& ms) {
  if (!ms) return;
  Series& s = mStages[stage];
  s.ms.push_back(*ms);
  s.frame.push_back(mFrames);
}

void LiveStats::add(const PipelineTimings& t, double latencyMs) {
  record("conditioning", t.conditionMs);
  record("normals", t.normalsMs);
  record("tracking", t.trackingMs);
  record("fusion", t.fusionMs);
  record("light_estimation", t.lightEstimationMs);
  record("environment", t.environmentMs);
  record("render", t.renderMs);
  double geometry = 0.0;
  for (const std::optional<double>& ms : {t.conditionMs, t.normalsMs, t.trackingMs, t.fusionMs}) {
    geometry += ms.value_or(0.0);
  }
  mGeometry.ms.push_back(geometry);
  mGeometry.frame.push_back(mFrames);
  mLatency.ms.push_back(latencyMs);
  mLatency.frame.push_back(mFrames);
  ++mFrames;
}

std::vector<double> LiveStats::counted(const std::vector<double>& samples,
                                       const std::vector<std::size_t>& frames) const {
  std::vector<double> out;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (frames[i] >= warmup()) out.push_back(samples[i]);
  }
  return out;
}

std::string LiveStats::progressText() const {
  std::string text;
  char part[64];
  const auto add = [&](const char* name, const Series& s) {
    if (s.ms.empty()) return;
    std::snprintf(part, sizeof part, "%s%s %.1f", text.empty() ? "" : ", ", name,
                  percentiles(s.ms)["p50"].get<double>());
    text += part;
  };
  for (const char* stage : kStages) {
    const auto it = mStages.find(stage);
    if (it != mStages.end()) add(stage, it->second);
  }
  add("geometry", mGeometry);
  add("latency", mLatency);
  return text.empty() ? text : "p50 ms: " + text;
}

nlohmann::json LiveStats::toJson(std::size_t dropped, const nlohmann::json& rates) const {
  nlohmann::json stages = nlohmann::json::object();
  for (const char* stage : kStages) {
    const auto it = mStages.find(stage);
    stages[stage] = it == mStages.end() ? nlohmann::json()
                                        : percentiles(counted(it->second.ms, it->second.frame));
  }
  nlohmann::json j = {{"frames", mFrames},
                      {"dropped", dropped},
                      {"warmup_frames", warmup()},
                      {"stages", stages},
                      {"geometry_ms", percentiles(counted(mGeometry.ms, mGeometry.frame))},
                      {"latency_ms", percentiles(counted(mLatency.ms, mLatency.frame))}};
  for (const auto& [key, value] : rates.items()) j[key] = value;
  return j;
}

}  // namespace geomr::cli
