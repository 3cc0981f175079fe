// OpenNI2 recordings (.oni) and live-device URIs, read through geomr::openSource().
//
// The golden values below were read from data/rgbd/oni/kinect-v1-12frames.oni with a standalone
// program using the OpenNI2 API directly (VideoStream::readFrame, manual playback), so they check
// the conversion independently of GeoMR's reader.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace {

using geomr::test::dataPath;

const std::string kRecording = "rgbd/oni/kinect-v1-12frames.oni";
constexpr double kDepthHfov = 1.0145;  // radians, as the recording's depth stream reports it

/// Raw frame 0 of the recording (millimetres and RGB bytes).
constexpr std::int64_t kFrame0DepthSumMm = 608764492;
constexpr int kFrame0DepthCentreMm = 2869;  // pixel (320, 240)
constexpr int kFrame0DepthAt100x50Mm = 3101;
constexpr std::int64_t kFrame0ColorSums[3] = {22498739, 16219998, 14832765};  // R, G, B
constexpr int kFrame0ColorAt100x50[3] = {144, 107, 98};
constexpr std::int64_t kFrame5DepthSumMm = 607899805;

std::vector<geomr::RgbdFrame> readAll(geomr::FrameSource& source) {
  std::vector<geomr::RgbdFrame> frames;
  while (auto frame = source.next()) frames.push_back(std::move(*frame));
  return frames;
}

/// Depth in whole millimetres; fails the test for a value that is not one.
std::int64_t depthSumMm(const cv::Mat& depth) {
  std::int64_t sum = 0;
  int offGrid = 0;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const double mm = 1000.0 * depth.at<float>(v, u);
      const double rounded = std::round(mm);
      if (std::abs(mm - rounded) > 1e-3) ++offGrid;  // 1e-6 m
      sum += static_cast<std::int64_t>(rounded);
    }
  }
  EXPECT_EQ(offGrid, 0) << "depth values that are not whole millimetres";
  return sum;
}

double medianValidDepth(const cv::Mat& depth) {
  std::vector<float> valid;
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      if (depth.at<float>(v, u) > 0.0f) valid.push_back(depth.at<float>(v, u));
    }
  }
  if (valid.empty()) return 0.0;
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  return valid[valid.size() / 2];
}

bool sameImage(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  if (a.empty()) return true;
  cv::Mat diff;
  cv::compare(a.reshape(1), b.reshape(1), diff, cv::CMP_NE);
  return cv::countNonZero(diff) == 0;
}

std::uint32_t readU32(const std::string& bytes, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes.at(at + i));
  return v;
}

/// Where the data of frame `n` of one stream lies in an ONI file. The file is a "NI10" header of
/// 24 bytes, then records of a 28-byte header ("NIR\0", type, node id, fields size, payload
/// size, undo position) followed by fields and payload. Type 13 adds a node (name, node type:
/// 2 depth, 3 image), type 10 holds one frame, type 11 ends the file.
std::pair<std::size_t, std::size_t> framePayload(const std::string& bytes, std::uint32_t nodeType,
                                                 int n) {
  std::vector<std::uint32_t> nodeTypes(64, 0);
  std::size_t at = 24;
  while (at + 28 <= bytes.size() && bytes.compare(at, 4, std::string("NIR\0", 4)) == 0) {
    const std::uint32_t type = readU32(bytes, at + 4);
    const std::uint32_t node = readU32(bytes, at + 8);
    const std::uint32_t fields = readU32(bytes, at + 12);
    const std::uint32_t payload = readU32(bytes, at + 16);
    if (type == 11 || node >= nodeTypes.size()) break;
    if (type == 13) nodeTypes[node] = readU32(bytes, at + 32 + readU32(bytes, at + 28));
    if (type == 10 && nodeTypes[node] == nodeType && n-- == 0) return {at + fields, payload};
    at += fields + payload;
  }
  throw std::runtime_error("test: frame not found in the ONI file");
}

/// A copy of the recording whose frame `n` of one stream cannot be decoded.
std::string corruptFrame(const geomr::test::TempDir& tmp, std::uint32_t nodeType, int n) {
  std::ifstream in(dataPath(kRecording), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto [offset, size] = framePayload(bytes, nodeType, n);
  // Overwrites the JPEG signature of a colour frame or the block header of a depth frame.
  bytes.replace(offset, std::min<std::size_t>(64, size), 64, '\xff');
  const std::string path = tmp / ("corrupt-" + std::to_string(nodeType) + ".oni");
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

/// Opens `spec` and reads every frame, so that an error at open or at any frame surfaces.
void openAndDrain(const std::string& spec) {
  auto source = geomr::openSource(spec);
  while (source->next()) {
  }
}

TEST(OpenNI2Source, ReportsRecordingInfo) {
  const std::string path = dataPath(kRecording);
  auto source = geomr::openSource(path);
  const geomr::SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "oni");
  EXPECT_EQ(info.location, path);
  ASSERT_TRUE(info.frameCount.has_value());
  EXPECT_EQ(*info.frameCount, 12u);
  EXPECT_TRUE(info.hasDepth);
  EXPECT_FALSE(info.hasPoses);
  EXPECT_TRUE(info.randomAccess);
  EXPECT_DOUBLE_EQ(info.depthScale, 1000.0);
  EXPECT_FALSE(info.intrinsicsFromFile);

  EXPECT_EQ(info.depth.width, 640);
  EXPECT_EQ(info.depth.height, 480);
  const double fx = 0.5 * 640 / std::tan(0.5 * kDepthHfov);
  EXPECT_NEAR(info.depth.fx, fx, 1.0);
  EXPECT_NEAR(info.depth.fy, fx, 1.0);
  EXPECT_NEAR(info.depth.cx, 319.5, 1e-9);
  EXPECT_NEAR(info.depth.cy, 239.5, 1e-9);
  // The recording stores no colour field of view: the depth camera's stands in.
  EXPECT_EQ(info.color.width, 640);
  EXPECT_EQ(info.color.height, 480);
  EXPECT_NEAR(info.color.fx, fx, 1.0);
  EXPECT_TRUE(info.depthToColor.matrix().isIdentity(1e-12));
}

TEST(OpenNI2Source, ReadsEveryFrameInMetresAndRgb) {
  auto source = geomr::openSource(dataPath(kRecording));
  const std::vector<geomr::RgbdFrame> frames = readAll(*source);
  ASSERT_EQ(frames.size(), 12u);
  EXPECT_FALSE(source->next().has_value());

  for (std::size_t i = 0; i < frames.size(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(i));
    const geomr::RgbdFrame& f = frames[i];
    EXPECT_EQ(f.index, i);
    ASSERT_EQ(f.depth.type(), CV_32FC1);
    EXPECT_EQ(f.depth.cols, 640);
    EXPECT_EQ(f.depth.rows, 480);
    ASSERT_EQ(f.color.type(), CV_8UC3);
    EXPECT_EQ(f.color.cols, 640);
    EXPECT_EQ(f.color.rows, 480);
    EXPECT_EQ(f.depthIntrinsics, source->info().depth);
    EXPECT_EQ(f.colorIntrinsics, source->info().color);
    EXPECT_FALSE(f.cameraToWorld.has_value());
    const double median = medianValidDepth(f.depth);
    EXPECT_GT(median, 0.4);
    EXPECT_LT(median, 8.0);
    EXPECT_GT(f.validDepthFraction(), 0.5);
    double minDepth = 0.0;
    cv::minMaxLoc(f.depth, &minDepth);
    EXPECT_GE(minDepth, 0.0);  // 0 marks invalid, never negative or NaN
    EXPECT_EQ(cv::countNonZero(f.depth != f.depth), 0);
    depthSumMm(f.depth);
    if (i > 0) {
      EXPECT_GT(f.timestamp, frames[i - 1].timestamp);
    }
  }
  // Timestamps are the recording's microseconds in seconds, 30 fps.
  EXPECT_NEAR(frames[0].timestamp, 0.011680, 1e-9);
  EXPECT_NEAR(frames[11].timestamp - frames[0].timestamp, 11.0 / 30.0, 0.01);

  // Frame 0 against the raw values OpenNI2 delivers.
  const geomr::RgbdFrame& first = frames[0];
  EXPECT_EQ(depthSumMm(first.depth), kFrame0DepthSumMm);
  EXPECT_FLOAT_EQ(first.depth.at<float>(240, 320), kFrame0DepthCentreMm / 1000.0f);
  EXPECT_FLOAT_EQ(first.depth.at<float>(50, 100), kFrame0DepthAt100x50Mm / 1000.0f);
  std::vector<cv::Mat> channels;
  cv::split(first.color, channels);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(static_cast<std::int64_t>(cv::sum(channels[c])[0]), kFrame0ColorSums[c])
        << "channel " << c << " (expected R, G, B order)";
    EXPECT_EQ(first.color.at<cv::Vec3b>(50, 100)[c], kFrame0ColorAt100x50[c]);
  }
  EXPECT_EQ(depthSumMm(frames[5].depth), kFrame5DepthSumMm);
}

TEST(OpenNI2Source, RandomAccessMatchesSequentialReading) {
  auto source = geomr::openSource(dataPath(kRecording));
  ASSERT_TRUE(source->info().randomAccess);
  const std::vector<geomr::RgbdFrame> frames = readAll(*source);
  ASSERT_EQ(frames.size(), 12u);

  // Backwards (reopens the recording), forwards with a gap, the last frame and the first.
  for (std::size_t index : {5u, 2u, 3u, 9u, 11u, 0u, 5u}) {
    SCOPED_TRACE("read(" + std::to_string(index) + ")");
    const geomr::RgbdFrame f = source->read(index);
    EXPECT_EQ(f.index, index);
    EXPECT_EQ(source->position(), index + 1);
    EXPECT_DOUBLE_EQ(f.timestamp, frames[index].timestamp);
    EXPECT_TRUE(sameImage(f.depth, frames[index].depth));
    EXPECT_TRUE(sameImage(f.color, frames[index].color));
  }
  // Sequential reading goes on from the cursor.
  source->seek(10);
  auto tenth = source->next();
  ASSERT_TRUE(tenth.has_value());
  EXPECT_TRUE(sameImage(tenth->depth, frames[10].depth));
  auto eleventh = source->next();
  ASSERT_TRUE(eleventh.has_value());
  EXPECT_TRUE(sameImage(eleventh->depth, frames[11].depth));
  EXPECT_FALSE(source->next().has_value());
  EXPECT_THROW(source->read(12), geomr::PreconditionError);
}

TEST(OpenNI2Source, ReadFramesRangeUsesRandomAccess) {
  auto source = geomr::openSource(dataPath(kRecording));
  geomr::ReadOptions options;
  options.first = 4;
  options.last = 7;
  std::vector<std::size_t> indices;
  const geomr::ReadSummary summary =
      geomr::readFrames(*source, options, [&](const geomr::RgbdFrame& f) {
        indices.push_back(f.index);
        return true;
      });
  EXPECT_EQ(summary.framesRead, 3u);
  EXPECT_EQ(indices, (std::vector<std::size_t>{4, 5, 6}));
}

TEST(OpenNI2Source, TruncatedRecordingsThrowInputError) {
  const std::string path = dataPath(kRecording);
  const auto size = static_cast<long>(std::filesystem::file_size(path));
  geomr::test::TempDir tmp;
  // Half the file, its header only, and the file without the seek tables at its end.
  for (long bytes : {size / 2, 1000L, 24L, size - 100}) {
    SCOPED_TRACE(std::to_string(bytes) + " bytes");
    const std::string truncated = tmp / ("truncated-" + std::to_string(bytes) + ".oni");
    geomr::test::copyBytes(path, truncated, bytes);
    try {
      openAndDrain(truncated);
      ADD_FAILURE() << "no error for a truncated recording";
    } catch (const geomr::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(truncated), std::string::npos) << e.what();
    }
  }
}

TEST(OpenNI2Source, UndecodableFrameIsAFrameErrorAndPairsStayAligned) {
  auto reference = geomr::openSource(dataPath(kRecording));
  const std::vector<geomr::RgbdFrame> frames = readAll(*reference);
  ASSERT_EQ(frames.size(), 12u);
  geomr::test::TempDir tmp;
  for (const auto& [nodeType, stream] : {std::pair<std::uint32_t, std::string>{2, "depth"},
                                         std::pair<std::uint32_t, std::string>{3, "colour"}}) {
    SCOPED_TRACE(stream);
    const std::string path = corruptFrame(tmp, nodeType, 5);
    auto source = geomr::openSource(path);
    ASSERT_EQ(source->info().frameCount, 12u);
    for (std::size_t i = 0; i < 12; ++i) {
      SCOPED_TRACE("frame " + std::to_string(i));
      if (i == 5) {
        try {
          source->next();
          ADD_FAILURE() << "no error for the corrupt frame";
        } catch (const geomr::FrameError& e) {
          EXPECT_EQ(e.index(), 5u);
          EXPECT_NE(std::string(e.what()).find(stream), std::string::npos) << e.what();
          EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
        }
        continue;
      }
      auto f = source->next();
      ASSERT_TRUE(f.has_value());
      EXPECT_TRUE(sameImage(f->depth, frames[i].depth));
      EXPECT_TRUE(sameImage(f->color, frames[i].color));
    }
    EXPECT_FALSE(source->next().has_value());
    // Random access around the bad frame, and readFrames() skipping it.
    EXPECT_TRUE(sameImage(source->read(6).color, frames[6].color));
    EXPECT_THROW(source->read(5), geomr::FrameError);
    EXPECT_TRUE(sameImage(source->read(4).depth, frames[4].depth));
    geomr::ReadOptions options;
    options.skipBadFrames = true;
    std::size_t skippedIndex = 0;
    const geomr::ReadSummary summary = geomr::readFrames(
        *source, options, [](const geomr::RgbdFrame&) { return true; },
        [&](const geomr::FrameError& e) { skippedIndex = e.index(); });
    EXPECT_EQ(summary.framesSkipped, 1u);
    EXPECT_EQ(skippedIndex, 5u);
  }
}

TEST(OpenNI2Source, IdleAtTheEndOfARecordingUsesNoCpu) {
  // libOniFile's player thread spins at the end of a recording while its streams run.
  auto source = geomr::openSource(dataPath(kRecording));
  ASSERT_EQ(readAll(*source).size(), 12u);
  const std::clock_t before = std::clock();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double cpuSeconds = static_cast<double>(std::clock() - before) / CLOCKS_PER_SEC;
  EXPECT_LT(cpuSeconds, 0.2);
}

TEST(OpenNI2Source, EmptyOrForeignFileThrowsInputError) {
  geomr::test::TempDir tmp;
  const std::string empty = tmp / "empty.oni";
  geomr::test::writeText(empty, "");
  EXPECT_THROW(openAndDrain(empty), geomr::InputError);

  const std::string text = tmp / "text.oni";
  geomr::test::writeText(text, "this is not an OpenNI recording, just text long enough\n");
  try {
    openAndDrain(text);
    ADD_FAILURE() << "no error for a text file";
  } catch (const geomr::InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(text), std::string::npos) << message;
    EXPECT_NE(message.find("NI10"), std::string::npos) << message;
  }
}

TEST(OpenNI2Source, ReopensAfterAnError) {
  // A failed open leaves OpenNI2 usable for the next source.
  geomr::test::TempDir tmp;
  const std::string truncated = tmp / "short.oni";
  geomr::test::copyBytes(dataPath(kRecording), truncated, 1000);
  EXPECT_THROW(geomr::openSource(truncated), geomr::InputError);
  auto source = geomr::openSource(dataPath(kRecording));
  EXPECT_EQ(readAll(*source).size(), 12u);
}

TEST(OpenNI2Source, TwoSourcesOnOneRecordingAreIndependent) {
  // OpenNI2 shares one player between opens of the same URI; each source must get its own.
  auto reference = geomr::openSource(dataPath(kRecording));
  const std::vector<geomr::RgbdFrame> frames = readAll(*reference);
  ASSERT_EQ(frames.size(), 12u);

  auto a = geomr::openSource(dataPath(kRecording));
  auto a0 = a->next();
  auto a1 = a->next();
  auto b = geomr::openSource(dataPath(kRecording));
  auto b0 = b->next();
  ASSERT_TRUE(a0 && a1 && b0);
  EXPECT_TRUE(sameImage(a0->depth, frames[0].depth));
  EXPECT_TRUE(sameImage(a1->depth, frames[1].depth));
  EXPECT_TRUE(sameImage(b0->depth, frames[0].depth));
  {
    // A third one, opened and closed in between, disturbs neither.
    auto c = geomr::openSource(dataPath(kRecording));
    EXPECT_TRUE(sameImage(c->read(7).depth, frames[7].depth));
  }
  auto a2 = a->next();
  auto b1 = b->next();
  ASSERT_TRUE(a2 && b1);
  EXPECT_TRUE(sameImage(a2->depth, frames[2].depth));
  EXPECT_TRUE(sameImage(b1->depth, frames[1].depth));
  EXPECT_EQ(readAll(*a).size(), 9u);
  EXPECT_EQ(readAll(*b).size(), 10u);
}

TEST(OpenNI2Source, OverlongPathThrowsInputError) {
  // OpenNI2 cannot open a device URI of 256 characters or more.
  geomr::test::TempDir tmp;
  std::filesystem::path folder = tmp.path();
  while (folder.string().size() < 260) folder /= std::string(40, 'd');
  std::filesystem::create_directories(folder);
  const std::string path = (folder / "recording.oni").string();
  geomr::test::copyBytes(dataPath(kRecording), path);
  try {
    geomr::openSource(path);
    ADD_FAILURE() << "no error for a path of " << path.size() << " characters";
  } catch (const geomr::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("characters"), std::string::npos) << e.what();
  }
}

/// True when `spec` names no usable sensor: the open (or the first read) must throw one of the
/// documented errors. A machine with a sensor attached skips the check.
void expectNoSensor(const std::string& spec) {
  std::unique_ptr<geomr::FrameSource> source;
  try {
    source = geomr::openSource(spec);
    source->next();
  } catch (const geomr::EnvironmentError& e) {
    EXPECT_NE(std::string(e.what()).find("OpenNI2"), std::string::npos) << e.what();
    return;
  } catch (const geomr::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("OpenNI2"), std::string::npos) << e.what();
    return;
  }
  EXPECT_EQ(source->info().format, "openni2");
  EXPECT_FALSE(source->info().frameCount.has_value());
  EXPECT_FALSE(source->info().randomAccess);
  GTEST_SKIP() << "an OpenNI2 sensor answered '" << spec << "'";
}

TEST(OpenNI2Source, UnknownDeviceUriThrows) { expectNoSensor("openni2://nonexistent-uri"); }

TEST(OpenNI2Source, FirstDeviceThrowsWithoutSensor) {
  expectNoSensor("openni2://");
  // Recordings opened before stay in OpenNI2's device list; they are not live devices.
  auto recording = geomr::openSource(dataPath(kRecording));
  ASSERT_TRUE(recording->next().has_value());
  expectNoSensor("openni2://");
}

TEST(OpenNI2Source, RecordingAsDeviceUriThrowsInputError) {
  EXPECT_THROW(geomr::openSource("openni2://" + dataPath(kRecording)), geomr::InputError);
}

}  // namespace
