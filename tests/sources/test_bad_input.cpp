// Bad input: each case gives a typed error whose message names the file and what was expected.

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::copySevenScenes;
using test::frameName;
using test::TempDir;
using test::writeText;

/// Runs `f`, expects exception E and returns its message.
template <typename E, typename F>
std::string messageOf(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
    return {};
  }
  ADD_FAILURE() << "no exception";
  return {};
}

using ::testing::HasSubstr;

constexpr std::array<uchar, 2> kSof0 = {0xFF, 0xC0};

TEST(BadInput, MissingSource) {
  const std::string msg = messageOf<InputError>([] { openSource("/nonexistent/geomr/seq"); });
  EXPECT_THAT(msg, HasSubstr("/nonexistent/geomr/seq"));
  EXPECT_THAT(msg, HasSubstr("does not exist"));
}

TEST(BadInput, FolderOfUnknownLayout) {
  TempDir dir;
  writeText(dir / "notes.txt", "hello\n");
  const std::string msg = messageOf<InputError>([&] { openSource(dir.path().string()); });
  EXPECT_THAT(msg, HasSubstr("no known layout"));
  EXPECT_THAT(msg, HasSubstr(dir.path().string()));
}

TEST(BadInput, FileOfUnknownKind) {
  TempDir dir;
  writeText(dir / "movie.mp4", "not a video");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir / "movie.mp4"); }),
              HasSubstr("unknown kind"));
}

TEST(BadInput, TruncatedImageIsAFrameErrorAndCanBeSkipped) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 3);
  const std::string color = dir / frameName(1, "color.jpg");
  test::copyBytes(test::sevenScenesDir() + "/" + frameName(1, "color.jpg"), color, 2000);
  auto source = openSource(dir.path().string());
  const std::string msg = messageOf<FrameError>([&] { source->read(1); });
  EXPECT_THAT(msg, HasSubstr(color));
  EXPECT_THAT(msg, HasSubstr("frame 1"));

  // Without skipping the sequence stops at the bad frame...
  source->seek(0);
  EXPECT_THROW(readFrames(*source, {}, [](const RgbdFrame&) { return true; }), FrameError);
  // ...with skipping it goes on and counts it.
  source->seek(0);
  ReadOptions skip;
  skip.skipBadFrames = true;
  std::vector<std::size_t> seen, skipped;
  const ReadSummary s = readFrames(
      *source, skip,
      [&](const RgbdFrame& f) {
        seen.push_back(f.index);
        return true;
      },
      [&](const FrameError& e) { skipped.push_back(e.index()); });
  EXPECT_EQ(s.framesRead, 2u);
  EXPECT_EQ(s.framesSkipped, 1u);
  EXPECT_EQ(seen, (std::vector<std::size_t>{0, 2}));
  EXPECT_EQ(skipped, (std::vector<std::size_t>{1}));
}

TEST(BadInput, TruncatedDepthPng) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 2);
  const std::string depth = dir / frameName(1, "depth.png");
  test::copyBytes(test::sevenScenesDir() + "/" + frameName(1, "depth.png"), depth, 5000);
  auto source = openSource(dir.path().string());
  EXPECT_THAT(messageOf<FrameError>([&] { source->read(1); }), HasSubstr(depth));
}

TEST(BadInput, EmptyImagesAreInputErrors) {
  // Found by fuzz/fuzz_depth_png and the other image harnesses: a 0-byte file reached
  // cv::imdecode, whose cv::Exception (!buf.empty()) escaped every image reader as an internal
  // error, and no frame with such an image could be skipped.
  TempDir dir;
  for (const char* name : {"empty.png", "empty.pgm", "empty.jpg", "empty.exr", "empty.hdr"}) {
    writeText(dir / name, "");
    for (const std::string& msg : {test::inputErrorOf([&] { readColorImage(dir / name); }),
                                   test::inputErrorOf([&] { readDepthImage16(dir / name); }),
                                   test::inputErrorOf([&] { readFloatImage(dir / name); })}) {
      EXPECT_THAT(msg, HasSubstr("'" + (dir / name) + "' is empty (0 bytes)"));
    }
  }
  copySevenScenes(dir / "seq", 3);
  writeText(dir / ("seq/" + frameName(1, "color.jpg")), "");
  auto source = openSource(dir / "seq");
  EXPECT_THAT(messageOf<FrameError>([&] { source->read(1); }), HasSubstr("is empty (0 bytes)"));
  ReadOptions skip;
  skip.skipBadFrames = true;
  source->seek(0);
  EXPECT_EQ(readFrames(*source, skip, [](const RgbdFrame&) { return true; }).framesSkipped, 1u);
}

TEST(BadInput, ImageHeadersBeyondOpenCVsLimitsAreInputErrors) {
  // OpenCV refuses images above 2^30 pixels by throwing cv::Exception after reading the header;
  // it escaped the image readers. JPEGs go through TurboJPEG, which GeoMR bounds itself. A PGM
  // header of 60000 x 60000 (3.6e9 pixels) and a JPEG whose frame header claims the same: the file
  // is 20 bytes or a few hundred.
  TempDir dir;
  const std::string pgm = dir / "big.pgm";
  writeText(pgm, "P5\n60000 60000\n65535\n\x01\x02");
  EXPECT_THAT(test::inputErrorOf([&] { readDepthImage16(pgm); }),
              HasSubstr("depth image '" + pgm + "' cannot be decoded (OpenCV: "));
  std::vector<uchar> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar(1, 2, 3)), jpeg));
  // Baseline frame header FF C0: length (2 bytes), precision (1), height (2), width (2).
  const auto sof = std::search(jpeg.begin(), jpeg.end(), kSof0.begin(), kSof0.end());
  ASSERT_NE(sof, jpeg.end());
  for (int i : {5, 7}) {
    sof[i] = 0xEA;  // 60000 = 0xEA60, big-endian
    sof[i + 1] = 0x60;
  }
  const std::string big = dir / "big.jpg";
  writeText(big, std::string(jpeg.begin(), jpeg.end()));
  EXPECT_THAT(test::inputErrorOf([&] { readColorImage(big); }),
              HasSubstr("colour image '" + big +
                        "' is 60000 x 60000 px; expected at most 16384 px a side"));
}

TEST(BadInput, CorruptJpegDataIsABadFrame) {
  // libjpeg recovers from corrupt entropy-coded data with a warning and returns an image whose
  // rest is garbage; OpenCV printed the warning and GeoMR used the image. A marker written into
  // the middle of the scan of a real 7-Scenes frame: OpenCV still decodes it, GeoMR's reader
  // (TurboJPEG, stop on warning) refuses it, and the source skips it as a bad frame.
  TempDir dir;
  copySevenScenes(dir / "seq", 3);
  const std::string color = dir / ("seq/" + frameName(1, "color.jpg"));
  std::ifstream in(color, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  bytes[bytes.size() / 2] = '\xFF';
  bytes[bytes.size() / 2 + 1] = '\xD3';  // RST3, out of sequence (the file has no restarts)
  writeText(color, bytes);
  const std::vector<uchar> encoded(bytes.begin(), bytes.end());
  EXPECT_FALSE(cv::imdecode(encoded, cv::IMREAD_COLOR).empty()) << "OpenCV accepts it";
  EXPECT_THAT(test::inputErrorOf([&] { readColorImage(color); }),
              HasSubstr("colour image '" + color + "' is corrupt (JPEG decoder warning: "));
  auto source = openSource(dir / "seq");
  EXPECT_THAT(messageOf<FrameError>([&] { source->read(1); }), HasSubstr("is corrupt"));
  ReadOptions skip;
  skip.skipBadFrames = true;
  source->seek(0);
  EXPECT_EQ(readFrames(*source, skip, [](const RgbdFrame&) { return true; }).framesSkipped, 1u);
}

TEST(BadInput, JpegDecodingMatchesOpenCV) {
  // The TurboJPEG path decodes a valid frame exactly as OpenCV's libjpeg path did (same
  // library, same IDCT and upsampling): no change to any result computed from colour.
  const std::string path = test::sevenScenesDir() + "/" + frameName(0, "color.jpg");
  cv::Mat reference;
  cv::cvtColor(cv::imread(path, cv::IMREAD_COLOR), reference, cv::COLOR_BGR2RGB);
  const cv::Mat rgb = readColorImage(path);
  ASSERT_EQ(rgb.size(), reference.size());
  EXPECT_EQ(cv::norm(rgb, reference, cv::NORM_INF), 0.0);
}

TEST(BadInput, DepthOfWrongTypeAndSize) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 3);
  const std::string eightBit = dir / frameName(1, "depth.png");
  cv::imwrite(eightBit, cv::Mat(480, 640, CV_8UC1, cv::Scalar(7)));
  const std::string small = dir / frameName(2, "depth.png");
  cv::imwrite(small, cv::Mat(240, 320, CV_16UC1, cv::Scalar(1000)));
  auto source = openSource(dir.path().string());
  const std::string typeMsg = messageOf<FrameError>([&] { source->read(1); });
  EXPECT_THAT(typeMsg, HasSubstr(eightBit));
  EXPECT_THAT(typeMsg, HasSubstr("is CV_8UC1; expected one 16-bit channel (CV_16UC1)"));
  const std::string sizeMsg = messageOf<FrameError>([&] { source->read(2); });
  EXPECT_THAT(sizeMsg, HasSubstr(small));
  EXPECT_THAT(sizeMsg, HasSubstr("320 x 240, expected 640 x 480"));
}

TEST(BadInput, MalformedPoseLine) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 2);
  const std::string pose = dir / frameName(1, "pose.txt");
  writeText(pose, "1 0 0 0\n0 1 0 0\n0 0 one 0\n0 0 0 1\n");
  auto source = openSource(dir.path().string());
  const std::string msg = messageOf<FrameError>([&] { source->read(1); });
  EXPECT_THAT(msg, HasSubstr(pose + "':3"));
  EXPECT_THAT(msg, HasSubstr("'one' is not a number"));
  writeText(pose, "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  EXPECT_THAT(messageOf<FrameError>([&] { source->read(1); }), HasSubstr("expected 4 rows"));
  writeText(pose, "2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_THAT(messageOf<FrameError>([&] { source->read(1); }), HasSubstr("not a rigid transform"));
}

TEST(BadInput, MalformedIntrinsicsNaNAndZeroFocal) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 1);
  const std::string k = dir / "camera-intrinsics.txt";
  writeText(k, "585 0 320\n0 585\n0 0 1\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr(k + "':2: expected 3 numbers"));
  writeText(k, "nan 0 320\n0 585 240\n0 0 1\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("focal length"));
  writeText(k, "0 0 320\n0 585 240\n0 0 1\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("expected finite and > 0"));
}

TEST(BadInput, TumNonMonotonicTimestampsAndMalformedLines) {
  TempDir dir;
  fs::create_directories(dir.path() / "rgb");
  writeText(dir / "depth.txt", "1.00 d/0.png\n1.03 d/1.png\n");
  writeText(dir / "rgb.txt", "1.00 rgb/0.png\n0.90 rgb/1.png\n");
  std::string msg = messageOf<InputError>([&] { openSource(dir.path().string()); });
  EXPECT_THAT(msg, HasSubstr("rgb.txt':2"));
  EXPECT_THAT(msg, HasSubstr("non-monotonic"));
  writeText(dir / "rgb.txt", "1.00\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("expected 'timestamp filename'"));
  writeText(dir / "rgb.txt", "abc rgb/0.png\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("is not a timestamp"));
}

TEST(BadInput, TumGroundTruthLines) {
  TempDir dir;
  cv::imwrite(dir / "c.png", cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(90)));
  writeText(dir / "rgb.txt", "1.00 c.png\n");
  writeText(dir / "depth.txt", "1.00 d.png\n");
  writeText(dir / "groundtruth.txt", "1.0 0 0 0 0 0 0\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("groundtruth.txt':1: expected 8 numbers"));
  writeText(dir / "groundtruth.txt", "1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("non-monotonic"));
}

TEST(BadInput, RedwoodTrajectoryCountMismatch) {
  TempDir dir;
  fs::create_directories(dir.path() / "color");
  fs::create_directories(dir.path() / "depth");
  fs::copy_file(test::sevenScenesDir() + "/" + frameName(0, "color.jpg"),
                dir.path() / "color/0.jpg");
  fs::copy_file(test::sevenScenesDir() + "/" + frameName(0, "depth.png"),
                dir.path() / "depth/0.png");
  writeText(dir / "trajectory.log",
            "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 0 2\n1 0 0 0\n"
            "0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("has 2 poses for 1 frames"));
  writeText(dir / "trajectory.log", "0 0 1\n1 0 0 0\n0 1 0 0\n");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("not a multiple of 5"));
}

TEST(BadInput, SingleFrameWithoutColour) {
  TempDir dir;
  fs::copy_file(test::dataPath("rgbd/single/tum/TUM_depth.png"), dir.path() / "TUM_depth.png");
  EXPECT_THAT(messageOf<InputError>([&] { openSource(dir.path().string()); }),
              HasSubstr("has no TUM_color image"));
}

TEST(BadInput, BadDepthScaleOverride) {
  SourceOverrides o;
  o.depthScale = 0.0;
  EXPECT_THAT(messageOf<InputError>([&] { openSource(test::sevenScenesDir(), o); }),
              HasSubstr("depth scale"));
}

}  // namespace
}  // namespace geomr
