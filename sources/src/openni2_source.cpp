// OpenNI2 sources: `.oni` recordings and live sensors (Kinect v1, Xtion, Astra, ...).
//
// Behaviour of libOpenNI2 2.2 (Debian 12) this file relies on, checked with the bundled
// 12-frame Kinect recording:
//  - Playback speed -1 ("manual") makes the player hand out the next record only when the
//    application reads, so a slow reader loses nothing. Speed 0 ("as fast as possible") runs the
//    player ahead of the reader and silently drops all but the newest frame of each stream.
//  - PlaybackControl::seek() crashes the player thread (SIGSEGV in libOniFile, upstream issue
//    OpenNI/OpenNI2#51, release builds only), and a failing seek deadlocks it. It is never called:
//    random access reopens the recording and reads forward instead.
//  - libOniFile trusts the container: a byte >= 0x80 in a property name, a generator node
//    without a codec, a frame before its node is ready and more crash it (20 random bytes at
//    random offsets of the first 30 KB crashed 45 of 200 files, 20 contiguous ones 11 of 200).
//    Every recording is therefore checked by validateOniContainer() (oni_container.hpp) before
//    Device::open() sees it; one that passes can still hold corrupt compressed frames (see
//    there). Truncated recordings fail that check too.
//  - A frame whose JPEG or depth block is corrupt is dropped by the player without a word; the
//    frame numbers of the stream keep the gap (see takeRecorded()).
//  - At the end of a recording the player thread spins on a full core while streams run, and
//    tearing a player down races with that thread (see ~Player()).
//  - Opening the same path twice shares one player (see RecordingUris).
//  - With the stock /etc/openni2/OpenNI.ini nothing is printed. Console logging is switched off
//    after initialisation anyway, since an OpenNI.ini may turn it on.

#include <OpenNI.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "oni_container.hpp"
#include "source_detail.hpp"

namespace geomr::detail {
namespace {

/// How long a read waits for the next frame. Recordings deliver in milliseconds; a live sensor at
/// 30 fps (or 5 fps in some IR modes) well within this.
constexpr int kReadTimeoutMs = 2000;

std::string extendedError() {
  std::string text = openni::OpenNI::getExtendedError();
  // OpenNI2 indents its messages with a tab and ends them with a newline.
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return {};
  const auto last = text.find_last_not_of(" \t\r\n");
  return text.substr(first, last - first + 1);
}

/// OpenNI2 keeps one process-wide context. It is initialised on first use and never shut down:
/// shutdown() would invalidate the streams of every other source still open, and the process
/// exit releases it anyway.
void initializeOpenNI() {
  static std::once_flag once;
  static std::string failure;
  std::call_once(once, [] {
    if (openni::OpenNI::initialize() != openni::STATUS_OK) {
      const std::string reason = extendedError();
      failure = "cannot initialise OpenNI2" + (reason.empty() ? std::string() : ": " + reason);
      return;
    }
    openni::OpenNI::setLogConsoleOutput(false);
  });
  if (!failure.empty()) throw EnvironmentError(failure);
}

bool isDepthFormat(openni::PixelFormat f) {
  return f == openni::PIXEL_FORMAT_DEPTH_1_MM || f == openni::PIXEL_FORMAT_DEPTH_100_UM;
}

bool isColorFormat(openni::PixelFormat f) {
  return f == openni::PIXEL_FORMAT_RGB888 || f == openni::PIXEL_FORMAT_YUV422 ||
         f == openni::PIXEL_FORMAT_YUYV || f == openni::PIXEL_FORMAT_GRAY8;
}

std::string formatName(openni::PixelFormat f) {
  switch (f) {
    case openni::PIXEL_FORMAT_DEPTH_1_MM:
      return "DEPTH_1_MM";
    case openni::PIXEL_FORMAT_DEPTH_100_UM:
      return "DEPTH_100_UM";
    case openni::PIXEL_FORMAT_SHIFT_9_2:
      return "SHIFT_9_2";
    case openni::PIXEL_FORMAT_SHIFT_9_3:
      return "SHIFT_9_3";
    case openni::PIXEL_FORMAT_RGB888:
      return "RGB888";
    case openni::PIXEL_FORMAT_YUV422:
      return "YUV422";
    case openni::PIXEL_FORMAT_GRAY8:
      return "GRAY8";
    case openni::PIXEL_FORMAT_GRAY16:
      return "GRAY16";
    case openni::PIXEL_FORMAT_JPEG:
      return "JPEG";
    case openni::PIXEL_FORMAT_YUYV:
      return "YUYV";
  }
  return "pixel format " + std::to_string(static_cast<int>(f));
}

/// Live sensors start in whatever mode the driver likes (PS1080 depth may come as disparity
/// shifts, colour as YUV). Switches to a mode this file converts, preferring the current
/// resolution and frame rate, then 640 x 480 at 30 fps.
void chooseVideoMode(openni::VideoStream& stream, bool (*accepted)(openni::PixelFormat)) {
  const openni::VideoMode current = stream.getVideoMode();
  if (accepted(current.getPixelFormat())) return;
  const openni::Array<openni::VideoMode>& modes = stream.getSensorInfo().getSupportedVideoModes();
  int best = -1;
  int bestScore = -1;
  for (int i = 0; i < modes.getSize(); ++i) {
    const openni::VideoMode& m = modes[i];
    if (!accepted(m.getPixelFormat())) continue;
    const bool sameSize = m.getResolutionX() == current.getResolutionX() &&
                          m.getResolutionY() == current.getResolutionY();
    const bool vga = m.getResolutionX() == 640 && m.getResolutionY() == 480;
    const int score = (sameSize ? 4 : 0) + (vga ? 2 : 0) + (m.getFps() == 30 ? 1 : 0);
    if (score > bestScore) {
      best = i;
      bestScore = score;
    }
  }
  // Without a usable mode the format check after opening reports the problem.
  if (best >= 0) stream.setVideoMode(modes[best]);
}

/// OpenNI2 keeps one device per URI string and hands it to every open of that URI, so two
/// sources on one recording would share a single playback position. Each open recording therefore
/// gets its own spelling of the path ("dir/file.oni", "dir/./file.oni", ...), the shortest free.
class RecordingUris {
 public:
  static std::string acquire(const std::string& path) {
    std::lock_guard<std::mutex> lock(mutex());
    const auto slash = path.find_last_of('/');
    const std::string folder = slash == std::string::npos ? "" : path.substr(0, slash + 1);
    const std::string name = path.substr(folder.size());
    std::string uri = path;
    for (std::string dots; !inUse().insert(uri).second; dots += "./") uri = folder + dots + name;
    return uri;
  }
  static void release(const std::string& uri) {
    std::lock_guard<std::mutex> lock(mutex());
    inUse().erase(uri);
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static std::set<std::string>& inUse() {
    static std::set<std::string> uris;
    return uris;
  }
};

/// A recording URI held for the lifetime of one player.
struct UriLease {
  std::string uri;

  UriLease() = default;
  UriLease(const UriLease&) = delete;
  UriLease& operator=(const UriLease&) = delete;
  ~UriLease() {
    if (!uri.empty()) RecordingUris::release(uri);
  }
};

/// See ~Player().
constexpr std::chrono::milliseconds kPlayerQuietTime(10);

/// An opened device with its started streams.
struct Player {
  UriLease lease;  // first member: released after everything else
  openni::Device device;
  openni::VideoStream depth;
  openni::VideoStream color;
  bool recording = false;
  bool hasDepth = false;
  bool hasColor = false;
  /// Recordings: a frame read ahead of its turn (see OpenNI2Source::takeRecorded()).
  openni::VideoFrameRef pendingDepth;
  openni::VideoFrameRef pendingColor;
  /// Recordings: frame number of frame 0 minus 1 per stream, known after the first frame.
  std::optional<long long> depthNumberOffset;
  std::optional<long long> colorNumberOffset;

  Player() = default;
  Player(const Player&) = delete;
  Player& operator=(const Player&) = delete;
  // Streams go before their device (the order of OpenNI2's samples): closing the device first
  // lets libOniFile's player thread push one more frame into a stream being torn down, which
  // segfaulted in every stress run. The player thread also walks its stream list without a lock;
  // destroying a stream while it does crashed 2 in 5,000 closes at the end of a recording,
  // where the thread spins. Stopped streams make it look at the list only every 10 ms, so a
  // pause before destroying them closes that window (no crash in 10,000 closes).
  ~Player() {
    pendingDepth.release();
    pendingColor.release();
    depth.stop();
    color.stop();
    if (recording) std::this_thread::sleep_for(kPlayerQuietTime);
    depth.destroy();
    color.destroy();
    device.close();
  }
};

/// What identifies the source in messages.
struct Origin {
  std::string path;  ///< the recording, empty for a live device
  std::string uri;   ///< the live device's URI, empty for the first one

  bool isFile() const { return !path.empty(); }
  std::string name() const {
    if (isFile()) return "OpenNI2 recording '" + path + "'";
    return uri.empty() ? std::string("the first OpenNI2 device") : "OpenNI2 device '" + uri + "'";
  }
  /// Bad recordings are the input's fault; a failing sensor is the machine's.
  [[noreturn]] void fail(const std::string& message) const {
    if (isFile()) throw InputError(name() + ": " + message);
    throw EnvironmentError(name() + ": " + message);
  }
};

/// Why Device::open() refused a recording that passed validateOniContainer().
std::string openFailureReason() {
  const std::string reason = extendedError();
  return reason.empty() ? "OpenNI2 cannot parse it (corrupt recording?)" : reason;
}

/// Recordings opened in this process stay in OpenNI2's device list (under their path), and
/// ANY_DEVICE would open the first of them. A real sensor's URI is never a file name.
bool isRecordingUri(const std::string& uri) {
  std::string tail = uri.size() >= 4 ? uri.substr(uri.size() - 4) : uri;
  for (char& c : tail) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::error_code ec;
  return tail == ".oni" || std::filesystem::is_regular_file(uri, ec);
}

/// URI of the first live sensor, empty when there is none.
std::string firstLiveDevice() {
  openni::Array<openni::DeviceInfo> devices;
  openni::OpenNI::enumerateDevices(&devices);
  for (int i = 0; i < devices.getSize(); ++i) {
    const char* uri = devices[i].getUri();
    if (uri != nullptr && *uri != '\0' && !isRecordingUri(uri)) return uri;
  }
  return {};
}

std::unique_ptr<Player> openPlayer(const Origin& origin) {
  initializeOpenNI();
  auto player = std::make_unique<Player>();
  if (origin.isFile()) {
    player->lease.uri = RecordingUris::acquire(origin.path);
    // OpenNI2 cuts device URIs at ONI_MAX_STR and then fails to find the device it opened.
    if (player->lease.uri.size() >= ONI_MAX_STR) {
      throw InputError("cannot open OpenNI2 recording '" + origin.path + "': its path has " +
                       std::to_string(player->lease.uri.size()) +
                       " characters, OpenNI2 handles at most " + std::to_string(ONI_MAX_STR - 1));
    }
  }
  std::string target;
  if (origin.isFile()) {
    target = player->lease.uri;
  } else if (origin.uri.empty()) {
    target = firstLiveDevice();
    if (target.empty()) throw EnvironmentError("no OpenNI2 device found");
  } else if (isRecordingUri(origin.uri)) {
    throw InputError("'openni2://" + origin.uri +
                     "' names a recording, not a live device (open the file without "
                     "'openni2://')");
  } else {
    target = origin.uri;
  }
  if (player->device.open(target.c_str()) != openni::STATUS_OK) {
    if (origin.isFile()) {
      throw InputError("cannot open OpenNI2 recording '" + origin.path +
                       "': " + openFailureReason());
    }
    const std::string reason = extendedError();
    throw EnvironmentError("cannot open OpenNI2 device '" + target + "'" +
                           (reason.empty() ? std::string() : ": " + reason));
  }

  openni::PlaybackControl* playback = player->device.getPlaybackControl();
  player->recording = playback != nullptr;
  if (origin.isFile() != (playback != nullptr)) {
    origin.fail(origin.isFile() ? "opened as a live device, not as a recording"
                                : "is a recording, not a live device");
  }

  auto create = [&](openni::SensorType sensor, openni::VideoStream& stream, const char* what) {
    if (!player->device.hasSensor(sensor)) return false;
    if (stream.create(player->device, sensor) != openni::STATUS_OK) {
      origin.fail(std::string("cannot create the ") + what + " stream: " + extendedError());
    }
    // A recording may list a sensor whose stream holds no frame; treat it as absent.
    if (playback != nullptr && playback->getNumberOfFrames(stream) <= 0) {
      stream.destroy();
      return false;
    }
    return true;
  };
  player->hasDepth = create(openni::SENSOR_DEPTH, player->depth, "depth");
  player->hasColor = create(openni::SENSOR_COLOR, player->color, "colour");
  if (!player->hasDepth && !player->hasColor) {
    origin.fail(origin.isFile() ? "holds no depth or colour frames"
                                : "has no depth or colour sensor");
  }

  if (playback != nullptr) {
    playback->setRepeatEnabled(false);
    // Manual speed: see the top of this file.
    if (playback->setSpeed(-1.0f) != openni::STATUS_OK) {
      origin.fail("cannot set manual playback speed: " + extendedError());
    }
  } else {
    if (player->hasDepth) chooseVideoMode(player->depth, isDepthFormat);
    if (player->hasColor) chooseVideoMode(player->color, isColorFormat);
    if (player->hasDepth && player->hasColor) {
      // Registered depth shares the colour camera's grid, so no extrinsics are needed.
      if (player->device.isImageRegistrationModeSupported(
              openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR)) {
        player->device.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR);
      }
      // Best effort: pairs the frames of both streams in the driver where it can.
      player->device.setDepthColorSyncEnabled(true);
    }
  }

  if (player->hasDepth && player->depth.start() != openni::STATUS_OK) {
    origin.fail("cannot start the depth stream: " + extendedError());
  }
  if (player->hasColor && player->color.start() != openni::STATUS_OK) {
    origin.fail("cannot start the colour stream: " + extendedError());
  }
  return player;
}

/// Horizontal field of view of a stream, or 0 when the stream does not report one.
double fieldOfView(openni::VideoStream& stream) {
  const double fov = stream.getHorizontalFieldOfView();
  return std::isfinite(fov) && fov > 0.0 && fov < 3.1 ? fov : 0.0;
}

CameraIntrinsics intrinsicsFromFov(int width, int height, double fov) {
  if (fov > 0.0) return CameraIntrinsics::fromHorizontalFov(width, height, fov);
  // Focal length 0 makes openSource() reject the camera unless intrinsics are overridden.
  return CameraIntrinsics::fromFocal(width, height, 0.0, 0.0, 0.5 * width - 0.5,
                                     0.5 * height - 0.5);
}

/// Size and pixel format of a stream when the source was opened; every frame must match.
/// (openni::VideoMode itself leaves its fields uninitialised.)
struct StreamLayout {
  int width = 0;
  int height = 0;
  openni::PixelFormat format{};

  StreamLayout() = default;
  explicit StreamLayout(const openni::VideoMode& mode)
      : width(mode.getResolutionX()),
        height(mode.getResolutionY()),
        format(mode.getPixelFormat()) {}
};
struct Layout {
  StreamLayout depth;
  StreamLayout color;
};

SourceInfo describe(Player& player, const Origin& origin, Layout& layout) {
  SourceInfo info;
  info.format = origin.isFile() ? "oni" : "openni2";
  info.hasTimestamps = true;
  info.location = origin.isFile() ? origin.path : "openni2://" + origin.uri;
  info.hasDepth = player.hasDepth;
  info.randomAccess = origin.isFile();
  info.hasPoses = false;
  info.intrinsicsFromFile = false;

  double depthFov = 0.0;
  double colorFov = 0.0;
  if (player.hasDepth) {
    layout.depth = StreamLayout(player.depth.getVideoMode());
    const openni::PixelFormat f = layout.depth.format;
    if (!isDepthFormat(f)) {
      origin.fail("depth pixel format " + formatName(f) +
                  " is not supported (expected DEPTH_1_MM or DEPTH_100_UM)");
    }
    info.depthScale = f == openni::PIXEL_FORMAT_DEPTH_1_MM ? 1000.0 : 10000.0;
    depthFov = fieldOfView(player.depth);
  }
  if (player.hasColor) {
    layout.color = StreamLayout(player.color.getVideoMode());
    const openni::PixelFormat f = layout.color.format;
    if (!isColorFormat(f)) {
      origin.fail("colour pixel format " + formatName(f) +
                  " is not supported (expected RGB888, YUV422, YUYV or GRAY8)");
    }
    colorFov = fieldOfView(player.color);
  }
  // Kinect recordings store no colour field of view; the depth camera's is the nearest guess
  // (58.5 vs 62 degrees on a Kinect v1). Override the colour intrinsics when that matters.
  if (colorFov == 0.0) colorFov = depthFov;
  if (depthFov == 0.0) depthFov = colorFov;

  const bool registered =
      player.hasDepth && player.hasColor &&
      player.device.getImageRegistrationMode() == openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR;
  if (player.hasDepth) {
    // Registered depth lies in the colour camera's grid (at the depth resolution).
    info.depth = intrinsicsFromFov(layout.depth.width, layout.depth.height,
                                   registered ? colorFov : depthFov);
  }
  if (player.hasColor) {
    info.color = intrinsicsFromFov(layout.color.width, layout.color.height, colorFov);
  } else {
    // Depth only: decode() fills a black colour image in the depth grid, so the colour camera is
    // the depth camera.
    info.color = info.depth;
  }
  // The sensors' depth-to-colour extrinsics are not exposed by OpenNI2; without registration the
  // colour camera is taken to coincide with the depth camera (a few centimetres off on a Kinect).
  info.depthToColor = RigidTransform::identity();

  if (origin.isFile()) {
    openni::PlaybackControl* playback = player.device.getPlaybackControl();
    // One frame of each stream per RgbdFrame: a shorter stream bounds the count.
    int count = 0;
    if (player.hasDepth) count = playback->getNumberOfFrames(player.depth);
    if (player.hasColor) {
      const int colorCount = playback->getNumberOfFrames(player.color);
      count = player.hasDepth ? std::min(count, colorCount) : colorCount;
    }
    info.frameCount = static_cast<std::size_t>(std::max(count, 0));
  }
  return info;
}

class OpenNI2Source final : public FrameSource {
 public:
  OpenNI2Source(SourceInfo info, Origin origin, Layout layout, std::unique_ptr<Player> player)
      : FrameSource(std::move(info)),
        mOrigin(std::move(origin)),
        mLayout(layout),
        mPlayer(std::move(player)) {}

 protected:
  std::optional<RgbdFrame> decode(std::size_t index) override {
    if (mOrigin.isFile()) moveTo(index);
    RgbdFrame frame;
    frame.index = index;
    // Frames are released before their streams may go (FrameError, end of the recording).
    openni::VideoFrameRef depth;
    openni::VideoFrameRef color;
    readIndex(index, depth, color);
    if (mPlayer->hasDepth) {
      frame.depth = convertDepth(depth, index);
      frame.timestamp = static_cast<double>(depth.getTimestamp()) / 1e6;
    }
    if (mPlayer->hasColor) {
      frame.color = convertColor(color, index);
      if (!mPlayer->hasDepth) frame.timestamp = static_cast<double>(color.getTimestamp()) / 1e6;
    } else {
      frame.color = cv::Mat::zeros(frame.depth.size(), CV_8UC3);
    }
    return frame;
  }

  // Positioning happens in decode(), which knows where the player stands.
  void doSeek(std::size_t) override {}

 private:
  static constexpr std::size_t kUnknownPosition = static_cast<std::size_t>(-1);

  /// Brings the recording to frame `index` without PlaybackControl::seek() (see the top of this
  /// file): backwards by reopening it, forwards by reading and dropping frames.
  void moveTo(std::size_t index) {
    if (mPlayer && mPlayerPosition == index) return;
    // No player: reopening failed, or reading did, last time.
    if (!mPlayer || index < mPlayerPosition) {
      mPlayer.reset();  // the old player thread goes before the new one starts
      mPlayerPosition = kUnknownPosition;
      mPlayer = openPlayer(mOrigin);
      mPlayerPosition = 0;
    }
    while (mPlayerPosition < index) {
      const std::size_t skipped = mPlayerPosition;
      openni::VideoFrameRef depth;
      openni::VideoFrameRef color;
      try {
        readIndex(skipped, depth, color);
      } catch (const FrameError& e) {
        // A missing frame on the way does not matter; a player that gave up does.
        if (!mPlayer) throw FrameError(index, std::string("cannot be reached: ") + e.what());
      }
    }
  }

  enum class Take { kGot, kMissing, kTimeout };

  /// Reads the frames of `index` (the player's next) into `depth` and `color`, advancing the
  /// player past it. Throws FrameError for a recording frame that is missing or unreadable and
  /// EnvironmentError when a live sensor stops delivering.
  void readIndex(std::size_t index, openni::VideoFrameRef& depth, openni::VideoFrameRef& color) {
    mPlayerPosition = kUnknownPosition;  // until both streams are read
    Take depthTake = Take::kGot;
    Take colorTake = Take::kGot;
    if (mPlayer->hasDepth) {
      depthTake = mPlayer->recording ? takeRecorded(mPlayer->depth, mPlayer->pendingDepth,
                                                    mPlayer->depthNumberOffset, index, depth)
                                     : takeLive(mPlayer->depth, depth);
    }
    if (depthTake != Take::kTimeout && mPlayer->hasColor) {
      colorTake = mPlayer->recording ? takeRecorded(mPlayer->color, mPlayer->pendingColor,
                                                    mPlayer->colorNumberOffset, index, color)
                                     : takeLive(mPlayer->color, color);
    }
    const char* what = depthTake != Take::kGot ? "depth" : "colour";
    const Take failure = depthTake != Take::kGot ? depthTake : colorTake;
    if (failure == Take::kTimeout) {
      const std::string message = std::string("no ") + what + " frame from " + mOrigin.name() +
                                  " within " + std::to_string(kReadTimeoutMs) + " ms";
      if (!mPlayer->recording) throw EnvironmentError(message + " (sensor disconnected?)");
      // The player is probably stuck at the end of the file, spinning (see below): it goes, and
      // the next read reopens the recording.
      depth.release();
      color.release();
      mPlayer.reset();
      throw FrameError(index, message + " (recording truncated or corrupt?)");
    }
    mPlayerPosition = index + 1;
    // At the end of a recording libOniFile's player thread spins on a full core until its
    // streams stop. Nothing more is read from this player (going back reopens the file).
    if (mInfo.frameCount && mPlayerPosition >= *mInfo.frameCount) {
      mPlayer->depth.stop();
      mPlayer->color.stop();
    }
    if (failure == Take::kMissing) {
      throw FrameError(index, std::string("the ") + what + " frame of " + mOrigin.name() +
                                  " is missing or cannot be decoded");
    }
  }

  /// A live sensor's latest frame.
  static Take takeLive(openni::VideoStream& stream, openni::VideoFrameRef& out) {
    return readStream(stream, out) ? Take::kGot : Take::kTimeout;
  }

  /// Frame `index` of a recorded stream. Recordings number each stream's frames 1, 2, 3, ...,
  /// and the player skips a frame it cannot decode (a corrupt JPEG or depth block), leaving a
  /// gap. Frame `index` is the one numbered index + 1: a gap tells which stream lost which frame,
  /// and the later frame waits in `pending` for its turn, so depth and colour stay paired.
  Take takeRecorded(openni::VideoStream& stream, openni::VideoFrameRef& pending,
                    std::optional<long long>& numberOffset, std::size_t index,
                    openni::VideoFrameRef& out) const {
    while (true) {
      if (!pending.isValid() && !readStream(stream, pending)) return Take::kTimeout;
      const long long number = pending.getFrameIndex();
      if (!numberOffset) {
        // Numbering that is not the position (beyond the frame count) counts from frame 0.
        const auto count = static_cast<long long>(mInfo.frameCount.value_or(0));
        numberOffset = number > count ? number - 1 - static_cast<long long>(index) : 0;
      }
      const long long expected = static_cast<long long>(index) + 1 + *numberOffset;
      if (number < expected) {
        pending.release();
        continue;
      }
      if (number > expected) return Take::kMissing;
      out = pending;
      pending.release();
      return Take::kGot;
    }
  }

  static bool readStream(openni::VideoStream& stream, openni::VideoFrameRef& frame) {
    openni::VideoStream* streams[] = {&stream};
    int ready = -1;
    return openni::OpenNI::waitForAnyStream(streams, 1, &ready, kReadTimeoutMs) ==
               openni::STATUS_OK &&
           stream.readFrame(&frame) == openni::STATUS_OK && frame.isValid();
  }

  void requireLayout(const openni::VideoFrameRef& frame, const StreamLayout& layout,
                     int bytesPerPixel, const char* what, std::size_t index) const {
    const int width = frame.getWidth();
    const int height = frame.getHeight();
    if (width != layout.width || height != layout.height) {
      throw FrameError(index, std::string(what) + " frame of " + mOrigin.name() + " is " +
                                  std::to_string(width) + " x " + std::to_string(height) +
                                  ", expected " + std::to_string(layout.width) + " x " +
                                  std::to_string(layout.height));
    }
    if (frame.getVideoMode().getPixelFormat() != layout.format ||
        frame.getStrideInBytes() < width * bytesPerPixel ||
        static_cast<std::int64_t>(frame.getDataSize()) <
            static_cast<std::int64_t>(frame.getStrideInBytes()) * height ||
        frame.getData() == nullptr) {
      throw FrameError(index, std::string(what) + " frame of " + mOrigin.name() +
                                  " has a different pixel format or too little data");
    }
  }

  cv::Mat convertDepth(const openni::VideoFrameRef& frame, std::size_t index) const {
    requireLayout(frame, mLayout.depth, 2, "depth", index);
    // OpenNI2 owns the buffer; convertTo() writes a new image. 0 (no reading) stays 0.
    const cv::Mat raw(frame.getHeight(), frame.getWidth(), CV_16UC1,
                      const_cast<void*>(frame.getData()),
                      static_cast<std::size_t>(frame.getStrideInBytes()));
    cv::Mat metres;
    raw.convertTo(metres, CV_32F, 1.0 / mInfo.depthScale);
    return metres;
  }

  cv::Mat convertColor(const openni::VideoFrameRef& frame, std::size_t index) const {
    const openni::PixelFormat format = mLayout.color.format;
    const bool packed =
        format == openni::PIXEL_FORMAT_YUV422 || format == openni::PIXEL_FORMAT_YUYV;
    const int bytesPerPixel = format == openni::PIXEL_FORMAT_RGB888 ? 3 : packed ? 2 : 1;
    requireLayout(frame, mLayout.color, bytesPerPixel, "colour", index);
    const int type = bytesPerPixel == 3 ? CV_8UC3 : bytesPerPixel == 2 ? CV_8UC2 : CV_8UC1;
    const cv::Mat raw(frame.getHeight(), frame.getWidth(), type, const_cast<void*>(frame.getData()),
                      static_cast<std::size_t>(frame.getStrideInBytes()));
    cv::Mat rgb;
    switch (format) {
      case openni::PIXEL_FORMAT_RGB888:
        rgb = raw.clone();
        break;
      // OpenNI2's YUV422 is UYVY byte order.
      case openni::PIXEL_FORMAT_YUV422:
        cv::cvtColor(raw, rgb, cv::COLOR_YUV2RGB_UYVY);
        break;
      case openni::PIXEL_FORMAT_YUYV:
        cv::cvtColor(raw, rgb, cv::COLOR_YUV2RGB_YUYV);
        break;
      default:
        cv::cvtColor(raw, rgb, cv::COLOR_GRAY2RGB);
        break;
    }
    return rgb;
  }

  Origin mOrigin;
  Layout mLayout;
  std::unique_ptr<Player> mPlayer;
  std::size_t mPlayerPosition = 0;  ///< index of the frame the player delivers next
};

}  // namespace

std::unique_ptr<FrameSource> makeOpenNI2Source(const std::string& path, const std::string& uri) {
  // Once per source: reopening for random access (moveTo()) plays the same file.
  if (!path.empty()) validateOniContainer(path);
  Origin origin{path, uri};
  std::unique_ptr<Player> player = openPlayer(origin);
  Layout layout;
  SourceInfo info = describe(*player, origin, layout);
  return std::make_unique<OpenNI2Source>(std::move(info), std::move(origin), layout,
                                         std::move(player));
}

}  // namespace geomr::detail
