// Every source format on real data: frame counts, sizes, intrinsics, depth values at pixels
// checked against the raw files, poses against the files they came from.

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::copySevenScenes;
using test::dataPath;
using test::frameName;
using test::sevenScenesDir;
using test::TempDir;

constexpr int kBundledFrames = 16;
/// Matrix entries (rotation: unitless, translation: metres) of parsed against stored poses.
constexpr double kPoseTolerance = 2e-4;
const cv::Point kProbes[] = {{320, 240}, {100, 100}, {600, 400}, {5, 470}, {450, 60}};

Eigen::Matrix4d readMatrixText(const std::string& path) {
  std::ifstream in(path);
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) in >> m(i / 4, i % 4);
  return m;
}

cv::Mat rawDepth(const std::string& path) { return cv::imread(path, cv::IMREAD_UNCHANGED); }

TEST(SevenScenesSource, InfoAndFramesMatchRawFiles) {
  auto source = openSource(sevenScenesDir());
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "7scenes");
  ASSERT_TRUE(info.frameCount);
  EXPECT_EQ(*info.frameCount, static_cast<std::size_t>(kBundledFrames));
  EXPECT_TRUE(info.hasPoses);
  EXPECT_TRUE(info.randomAccess);
  EXPECT_TRUE(info.intrinsicsFromFile);
  EXPECT_DOUBLE_EQ(info.depthScale, 1000.0);
  EXPECT_EQ(info.color.width, 640);
  EXPECT_EQ(info.color.height, 480);
  EXPECT_DOUBLE_EQ(info.color.fx, 585.0);
  EXPECT_DOUBLE_EQ(info.color.cy, 240.0);

  for (int i : {0, 7, 15}) {
    const RgbdFrame frame = source->read(i);
    EXPECT_EQ(frame.index, static_cast<std::size_t>(i));
    ASSERT_EQ(frame.depth.type(), CV_32FC1);
    ASSERT_EQ(frame.color.type(), CV_8UC3);
    const cv::Mat raw = rawDepth(sevenScenesDir() + "/" + frameName(i, "depth.png"));
    const cv::Mat bgr = cv::imread(sevenScenesDir() + "/" + frameName(i, "color.jpg"));
    for (const cv::Point& p : kProbes) {
      const uint16_t mm = raw.at<uint16_t>(p);
      const float expected = (mm == 0 || mm == 65535) ? 0.0f : mm / 1000.0f;
      EXPECT_NEAR(frame.depth.at<float>(p), expected, 1e-6) << "metres at " << p;
      // Colour is RGB inside GeoMR.
      EXPECT_EQ(frame.color.at<cv::Vec3b>(p)[0], bgr.at<cv::Vec3b>(p)[2]);
      EXPECT_EQ(frame.color.at<cv::Vec3b>(p)[2], bgr.at<cv::Vec3b>(p)[0]);
    }
    ASSERT_TRUE(frame.cameraToWorld);
    const Eigen::Matrix4d expected =
        readMatrixText(sevenScenesDir() + "/" + frameName(i, "pose.txt"));
    // Re-orthonormalised: 7-Scenes rotations are orthonormal to about 1e-4 only.
    EXPECT_LT((frame.cameraToWorld->matrix() - expected).cwiseAbs().maxCoeff(), kPoseTolerance);
  }
}

TEST(SevenScenesSource, RandomAccessEqualsSequentialReading) {
  auto source = openSource(sevenScenesDir());
  std::vector<cv::Mat> depths;
  while (auto frame = source->next()) depths.push_back(frame->depth);
  ASSERT_EQ(depths.size(), static_cast<std::size_t>(kBundledFrames));
  const RgbdFrame five = source->read(5);
  EXPECT_EQ(cv::norm(five.depth, depths[5], cv::NORM_INF), 0.0);
  EXPECT_EQ(source->position(), 6u);
  EXPECT_THROW(source->read(kBundledFrames), PreconditionError);
}

TEST(SevenScenesSource, ReadFramesHonoursHalfOpenRange) {
  auto source = openSource(sevenScenesDir());
  std::vector<std::size_t> seen;
  ReadOptions options;
  options.first = 3;
  options.last = 7;
  const ReadSummary s = readFrames(*source, options, [&](const RgbdFrame& f) {
    seen.push_back(f.index);
    return true;
  });
  EXPECT_EQ(s.framesRead, 4u);
  EXPECT_EQ(seen, (std::vector<std::size_t>{3, 4, 5, 6}));
}

TEST(ColorOnlySource, SevenScenesLayoutWithoutDepth) {
  TempDir dir;
  copySevenScenes(dir.path().string(), 3);
  for (int i = 0; i < 3; ++i) fs::remove(dir / frameName(i, "depth.png"));
  auto source = openSource(dir.path().string());
  EXPECT_EQ(source->info().format, "color-only");
  EXPECT_FALSE(source->info().hasDepth);
  EXPECT_TRUE(source->info().hasPoses);
  EXPECT_EQ(*source->info().frameCount, 3u);
  const RgbdFrame f = source->read(2);
  EXPECT_FALSE(f.hasDepth());
  EXPECT_EQ(f.color.size(), cv::Size(640, 480));
  ASSERT_TRUE(f.cameraToWorld);
}

/// Writes a TUM layout of the first `count` bundled 7-Scenes frames: depth rescaled to 5000 units
/// per metre, depth stamped 5 ms after colour, ground truth at 100 Hz with quaternions.
void writeTumLayout(const fs::path& dir, int count) {
  fs::create_directories(dir / "rgb");
  fs::create_directories(dir / "depth");
  std::ofstream rgb(dir / "rgb.txt"), depth(dir / "depth.txt"), gt(dir / "groundtruth.txt");
  rgb << "# color images\n# file: 'test'\n# timestamp filename\n";
  depth << "# depth maps\n";
  gt << "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n";
  gt.precision(17);
  rgb.precision(17);
  depth.precision(17);
  const double t0 = 1305031102.175304;
  for (int i = 0; i < count; ++i) {
    const double t = t0 + i / 30.0;
    const std::string name = std::to_string(i) + ".png";
    cv::imwrite((dir / "rgb" / name).string(),
                cv::imread(sevenScenesDir() + "/" + frameName(i, "color.jpg")));
    cv::Mat mm = rawDepth(sevenScenesDir() + "/" + frameName(i, "depth.png")), tum;
    mm.convertTo(tum, CV_16U, 5.0);
    cv::imwrite((dir / "depth" / name).string(), tum);
    rgb << t << " rgb/" << name << "\n";
    depth << t + 0.005 << " depth/" << name << "\n";
    const Eigen::Matrix4d m = readMatrixText(sevenScenesDir() + "/" + frameName(i, "pose.txt"));
    const Eigen::Quaterniond q(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
    gt << t << " " << m(0, 3) << " " << m(1, 3) << " " << m(2, 3) << " " << q.x() << " " << q.y()
       << " " << q.z() << " " << q.w() << "\n";
  }
  // An unmatched depth image 1 s later must not become a frame.
  depth << t0 + count / 30.0 + 1.0 << " depth/0.png\n";
}

TEST(TumSource, AssociatesAndParsesGroundTruth) {
  TempDir dir;
  writeTumLayout(dir.path(), 4);
  auto source = openSource(dir.path().string());
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "tum");
  EXPECT_EQ(*info.frameCount, 4u);
  EXPECT_DOUBLE_EQ(info.depthScale, 5000.0);
  EXPECT_DOUBLE_EQ(info.color.fx, 525.0);
  EXPECT_DOUBLE_EQ(info.color.cx, 319.5);
  EXPECT_TRUE(info.hasPoses);
  for (int i = 0; i < 4; ++i) {
    const RgbdFrame f = source->read(i);
    EXPECT_NEAR(f.timestamp, 1305031102.175304 + i / 30.0, 1e-6);
    const cv::Mat raw = rawDepth(sevenScenesDir() + "/" + frameName(i, "depth.png"));
    for (const cv::Point& p : kProbes) {
      const uint16_t mm = raw.at<uint16_t>(p);
      // 5000 units per metre, so mm * 5 / 5000 metres (65535 saturates in the rescale).
      if (mm != 65535) {
        EXPECT_NEAR(f.depth.at<float>(p), mm / 1000.0f, 1e-6);
      }
    }
    ASSERT_TRUE(f.cameraToWorld);
    const Eigen::Matrix4d expected =
        readMatrixText(sevenScenesDir() + "/" + frameName(i, "pose.txt"));
    EXPECT_LT((f.cameraToWorld->matrix() - expected).cwiseAbs().maxCoeff(), kPoseTolerance);
  }
}

TEST(TumSource, InterpolatesPoseBetweenGroundTruthSamples) {
  TempDir dir;
  writeTumLayout(dir.path(), 1);
  // Replace the ground truth by two samples bracketing the frame: 90 degrees about z apart.
  const double t = 1305031102.175304;
  std::ofstream gt(dir / "groundtruth.txt", std::ios::trunc);
  gt.precision(17);
  gt << t - 0.01 << " 0 0 0 0 0 0 1\n" << t + 0.01 << " 2 4 -2 0 0 0.70710678118 0.70710678118\n";
  gt.close();
  const RgbdFrame f = openSource(dir.path().string())->read(0);
  ASSERT_TRUE(f.cameraToWorld);
  EXPECT_LT((f.cameraToWorld->translation() - Eigen::Vector3d(1, 2, -1)).norm(), 1e-6);
  EXPECT_NEAR(Eigen::AngleAxisd(f.cameraToWorld->rotation()).angle(), M_PI / 4, 1e-6);
}

TEST(RedwoodSource, FoldersAndTrajectoryLog) {
  TempDir dir;
  fs::create_directories(dir.path() / "color");
  fs::create_directories(dir.path() / "depth");
  std::ofstream log(dir / "trajectory.log");
  log.precision(17);
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d", i);
    fs::copy_file(sevenScenesDir() + "/" + frameName(i, "color.jpg"),
                  dir.path() / "color" / (std::string(name) + ".jpg"));
    fs::copy_file(sevenScenesDir() + "/" + frameName(i, "depth.png"),
                  dir.path() / "depth" / (std::string(name) + ".png"));
    const Eigen::Matrix4d m = readMatrixText(sevenScenesDir() + "/" + frameName(i, "pose.txt"));
    log << i << " " << i << " " << i + 1 << "\n";
    for (int r = 0; r < 4; ++r)
      log << m(r, 0) << " " << m(r, 1) << " " << m(r, 2) << " " << m(r, 3) << "\n";
  }
  log.close();
  auto source = openSource(dir.path().string());
  EXPECT_EQ(source->info().format, "redwood");
  EXPECT_EQ(*source->info().frameCount, 3u);
  EXPECT_TRUE(source->info().hasPoses);
  EXPECT_DOUBLE_EQ(source->info().color.fx, 525.0);  // PrimeSense default without a JSON file
  const RgbdFrame f = source->read(2);
  const cv::Mat raw = rawDepth(sevenScenesDir() + "/" + frameName(2, "depth.png"));
  EXPECT_NEAR(f.depth.at<float>(240, 320), raw.at<uint16_t>(240, 320) / 1000.0f, 1e-6);
  const Eigen::Matrix4d expected =
      readMatrixText(sevenScenesDir() + "/" + frameName(2, "pose.txt"));
  EXPECT_LT((f.cameraToWorld->matrix() - expected).cwiseAbs().maxCoeff(), kPoseTolerance);

  // Open3D intrinsics JSON beside it is used.
  test::writeText(dir / "camera_intrinsic.json",
                  R"({"width": 640, "height": 480, "intrinsic_matrix": )"
                  R"([580.0, 0, 0, 0, 581.0, 0, 318.0, 241.0, 1]})");
  auto withJson = openSource(dir.path().string());
  EXPECT_DOUBLE_EQ(withJson->info().color.fx, 580.0);
  EXPECT_DOUBLE_EQ(withJson->info().color.fy, 581.0);
  EXPECT_DOUBLE_EQ(withJson->info().color.cy, 241.0);
}

TEST(SingleFrameSource, TumFrame) {
  auto source = openSource(dataPath("rgbd/single/tum"));
  EXPECT_EQ(source->info().format, "tum-frame");
  EXPECT_EQ(*source->info().frameCount, 1u);
  EXPECT_DOUBLE_EQ(source->info().depthScale, 5000.0);
  const RgbdFrame f = source->read(0);
  const cv::Mat raw = rawDepth(dataPath("rgbd/single/tum/TUM_depth.png"));
  for (const cv::Point& p : kProbes) {
    EXPECT_NEAR(f.depth.at<float>(p), raw.at<uint16_t>(p) / 5000.0f, 1e-6);
  }
  EXPECT_NEAR(f.depth.at<float>(240, 320), 10920 / 5000.0f, 1e-6);  // value read off the PNG
  // The same frame named by its depth file.
  EXPECT_EQ(openSource(dataPath("rgbd/single/tum/TUM_depth.png"))->info().format, "tum-frame");
}

/// NYU raw disparity straight from the file bytes (header, then 640 x 480 16-bit samples).
cv::Mat nyuDisparityFromBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t offset = bytes.size() - 640 * 480 * 2;
  cv::Mat d(480, 640, CV_16UC1);
  for (int i = 0; i < 640 * 480; ++i) {
    const auto lo = static_cast<uint8_t>(bytes[offset + 2 * i]);
    const auto hi = static_cast<uint8_t>(bytes[offset + 2 * i + 1]);
    d.at<uint16_t>(i / 640, i % 640) = static_cast<uint16_t>(lo | (hi << 8));  // little-endian
  }
  return d;
}

TEST(SingleFrameSource, NyuFrameDecodesDisparity) {
  auto source = openSource(dataPath("rgbd/single/nyu"));
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "nyu-frame");
  EXPECT_TRUE(info.color.hasDistortion());
  EXPECT_TRUE(info.depth.hasDistortion());
  EXPECT_NEAR(info.depth.fx, 582.6245, 1e-9);
  EXPECT_NEAR(info.depthToColor.translation().x(), -0.025032, 1e-9);  // metres, colour at -x
  const RgbdFrame f = source->read(0);
  const cv::Mat d = nyuDisparityFromBytes(dataPath("rgbd/single/nyu/NYU_depth.pgm"));
  int checked = 0;
  for (int v = 0; v < 480; v += 37) {
    for (int u = 0; u < 640; u += 41) {
      const uint16_t disparity = d.at<uint16_t>(v, u);
      const double z = disparity >= 2047 ? 0.0 : 351.3 / (1092.5 - disparity);
      EXPECT_NEAR(f.depth.at<float>(v, u), (z > 0 && z <= 10) ? z : 0.0, 1e-5) << u << "," << v;
      checked += z > 0;
    }
  }
  EXPECT_GT(checked, 100);
  // A real indoor scene: most valid depth between 0.5 and 10 m.
  EXPECT_GT(f.validDepthFraction(), 0.8);
}

TEST(SingleFrameSource, SunFrameUndoesBitRotation) {
  auto source = openSource(dataPath("rgbd/single/sun"));
  EXPECT_EQ(source->info().format, "sun-frame");
  const RgbdFrame f = source->read(0);
  const cv::Mat raw = rawDepth(dataPath("rgbd/single/sun/SUN_depth.png"));
  int valid = 0;
  for (int v = 0; v < raw.rows; v += 29) {
    for (int u = 0; u < raw.cols; u += 31) {
      const uint16_t s = raw.at<uint16_t>(v, u);
      const uint16_t mm = static_cast<uint16_t>(((s >> 3) | (s << 13)) & 0xFFFF);
      EXPECT_NEAR(f.depth.at<float>(v, u), mm / 1000.0f, 1e-6);
      valid += mm > 0;
    }
  }
  EXPECT_GT(valid, 50);
  cv::Mat validDepth = f.depth.clone();
  double maxDepth = 0;
  cv::minMaxLoc(validDepth, nullptr, &maxDepth);
  EXPECT_LT(maxDepth, 12.0);  // metres: the rotation was undone (raw values would be > 20 m)
}

TEST(SourceOverrides, DepthScaleAndIntrinsicsReplaceDefaults) {
  SourceOverrides o;
  o.depthScale = 2000.0;
  auto k = CameraIntrinsics::fromFocal(640, 480, 600, 601, 321, 239);
  o.colorIntrinsics = k;
  o.depthIntrinsics = k;
  auto source = openSource(sevenScenesDir(), o);
  EXPECT_DOUBLE_EQ(source->info().color.fy, 601.0);
  const RgbdFrame f = source->read(0);
  EXPECT_DOUBLE_EQ(f.depthIntrinsics.fx, 600.0);
  const cv::Mat raw = rawDepth(sevenScenesDir() + "/" + frameName(0, "depth.png"));
  EXPECT_NEAR(f.depth.at<float>(240, 320), raw.at<uint16_t>(240, 320) / 2000.0f, 1e-6);
}

TEST(CalibrationFiles, IntrinsicsTextAndTransform) {
  const CameraIntrinsics k =
      readIntrinsicsFile(sevenScenesDir() + "/camera-intrinsics.txt", 640, 480);
  EXPECT_DOUBLE_EQ(k.fx, 585.0);
  EXPECT_DOUBLE_EQ(k.cx, 320.0);
  const RigidTransform t = readTransformFile(sevenScenesDir() + "/" + frameName(3, "pose.txt"));
  const Eigen::Matrix4d expected =
      readMatrixText(sevenScenesDir() + "/" + frameName(3, "pose.txt"));
  EXPECT_LT((t.matrix() - expected).cwiseAbs().maxCoeff(), kPoseTolerance);
}

}  // namespace
}  // namespace geomr
