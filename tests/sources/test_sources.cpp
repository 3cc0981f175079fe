// Every source format on real data: frame counts, sizes, intrinsics, depth values at pixels
// checked against the raw files, poses against the files they came from.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "geomr/sources/synthetic_source.hpp"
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

// ---------------------------------------------------------------------------------------------
// synth://table: the scene's geometry (synthetic_source.hpp) gives the expected answers.

constexpr double kPi = 3.14159265358979323846;
/// Frame 0 of a single-frame source: the camera of the documented path at angle 0.
const Eigen::Vector3d kEye(0.0, -1.5, -1.8);
const Eigen::Vector3d kTableCentre(0.0, -0.75, 0.0);  ///< the table top centre, looked at
constexpr double kTableTopY = -0.75;                  ///< the table top is the plane y = -0.75

/// A plane dot(normal, p) + offset = 0 of the scene (world frame, normal unit, towards the
/// cameras) and a point on it.
struct ScenePlane {
  Eigen::Vector3d normal;
  double offset;
  Eigen::Vector3d point;
};
const ScenePlane kTableTop{{0, -1, 0}, kTableTopY, {0.45, kTableTopY, -0.3}};

/// The pixel whose centre sees `plane.point`, and the depth along the optical axis at which its
/// ray meets the plane (the ray parameter of the z = 1 ray).
struct PlanePixel {
  cv::Point pixel;
  double depth;
};
PlanePixel rayToPlane(const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
                      const ScenePlane& plane) {
  const Eigen::Vector3d c = cameraToWorld.inverse() * plane.point;
  const cv::Point pixel(static_cast<int>(std::lround(k.fx * c.x() / c.z() + k.cx)),
                        static_cast<int>(std::lround(k.fy * c.y() / c.z() + k.cy)));
  const Eigen::Vector3d ray((pixel.x - k.cx) / k.fx, (pixel.y - k.cy) / k.fy, 1.0);
  const Eigen::Vector3d d = cameraToWorld.rotation() * ray;
  const Eigen::Vector3d& o = cameraToWorld.translation();
  return {pixel, -(plane.normal.dot(o) + plane.offset) / plane.normal.dot(d)};
}

TEST(SyntheticSource, OpenSourceDetectsSynthAndReportsInfo) {
  auto source = openSource("synth://table?frames=3&width=320&height=240&seed=7");
  const SourceInfo& info = source->info();
  EXPECT_EQ(info.format, "synth");
  EXPECT_EQ(info.location, "synth://table?frames=3&width=320&height=240&seed=7");
  ASSERT_TRUE(info.frameCount);
  EXPECT_EQ(*info.frameCount, 3u);
  EXPECT_TRUE(info.hasDepth);
  EXPECT_TRUE(info.hasPoses);
  EXPECT_TRUE(info.randomAccess);
  EXPECT_EQ(info.color.width, 320);
  EXPECT_EQ(info.color.height, 240);
  // The default field of view (585 px at 640 wide) at half the width; principal point centred.
  EXPECT_DOUBLE_EQ(info.color.fx, 292.5);
  EXPECT_DOUBLE_EQ(info.color.fy, 292.5);
  EXPECT_DOUBLE_EQ(info.color.cx, 160.0);
  EXPECT_DOUBLE_EQ(info.color.cy, 120.0);
  EXPECT_TRUE(info.depthToColor.matrix().isIdentity());
  const auto* synthetic = dynamic_cast<const SyntheticSource*>(source.get());
  ASSERT_NE(synthetic, nullptr);
  EXPECT_EQ(synthetic->options().seed, 7u);
  EXPECT_TRUE(synthetic->options().noise.enabled);

  // Every key optional: the defaults are those of `geomr synth`.
  auto defaults = openSource("synth://table");
  EXPECT_EQ(*defaults->info().frameCount, 30u);
  EXPECT_EQ(defaults->info().color.width, 640);
  EXPECT_EQ(defaults->info().color.height, 480);
  EXPECT_DOUBLE_EQ(defaults->info().color.fx, 585.0);
  EXPECT_EQ(dynamic_cast<const SyntheticSource&>(*defaults).options().seed, 1u);

  const RgbdFrame f = source->read(2);
  EXPECT_EQ(f.index, 2u);
  ASSERT_EQ(f.color.type(), CV_8UC3);
  ASSERT_EQ(f.depth.type(), CV_32FC1);
  EXPECT_EQ(f.depth.size(), cv::Size(320, 240));
  EXPECT_DOUBLE_EQ(f.depthIntrinsics.fx, 292.5);
  ASSERT_TRUE(f.cameraToWorld);
  EXPECT_GT(f.validDepthFraction(), 0.5);
}

TEST(SyntheticSource, SameSeedSameFramesInAnyReadingOrder) {
  const std::string spec = "synth://table?frames=3&width=160&height=120&seed=11";
  auto forward = openSource(spec), backward = openSource(spec);
  std::vector<RgbdFrame> a, b(3);
  for (std::size_t i = 0; i < 3; ++i) a.push_back(forward->read(i));
  for (std::size_t i : {2, 0, 1}) b[i] = backward->read(i);
  for (std::size_t i = 0; i < 3; ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(cv::norm(a[i].depth, b[i].depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(a[i].color, b[i].color, cv::NORM_INF), 0.0);
    EXPECT_TRUE(a[i].cameraToWorld->matrix() == b[i].cameraToWorld->matrix());
  }
  // Frames differ from each other (the camera moves) and with the seed (the noise).
  EXPECT_GT(cv::norm(a[0].depth, a[1].depth, cv::NORM_INF), 0.0);
  auto other = openSource("synth://table?frames=3&width=160&height=120&seed=12");
  const cv::Mat otherDepth = other->read(1).depth;
  EXPECT_GT(cv::norm(a[1].depth, otherDepth, cv::NORM_INF), 0.0);
  // Ground truth does not depend on what was read last.
  const auto& synthetic = dynamic_cast<const SyntheticSource&>(*backward);
  const cv::Mat normals0 = synthetic.groundTruth(0).normals;
  backward->read(2);
  EXPECT_EQ(cv::norm(synthetic.groundTruth(0).normals, normals0, cv::NORM_INF), 0.0);
}

TEST(SyntheticSource, PosesFollowTheDocumentedArc) {
  auto source = openSource("synth://table?frames=1&width=160&height=120");
  const RigidTransform pose = *source->read(0).cameraToWorld;
  EXPECT_LT((pose.translation() - kEye).norm(), 1e-12);  // metres
  const Eigen::Matrix3d& r = pose.rotation();
  EXPECT_LT((r.col(2) - (kTableCentre - kEye).normalized()).norm(), 1e-12);  // looks at the table
  EXPECT_NEAR(r.col(0).y(), 0.0, 1e-12);                                     // image rows are level
  EXPECT_GT(r.col(1).y(), 0.0);  // image down is world down (+Y)
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);

  SyntheticSourceOptions o;
  o.frames = 5;
  o.sweepDeg = 40.0;
  const SyntheticSource arc(o);
  for (std::size_t i = 0; i < 5; ++i) {
    const double a = (static_cast<double>(i) / 4.0 - 0.5) * 40.0 * kPi / 180.0;
    const Eigen::Vector3d eye(1.8 * std::sin(a), -1.5, -1.8 * std::cos(a));
    EXPECT_LT((arc.pose(i).translation() - eye).norm(), 1e-12) << i;
  }
}

TEST(SyntheticSource, ExactDepthAndNormalsOfTableTopFloorAndWall) {
  auto source = openSource("synth://table?frames=1&noise=none&width=320&height=240");
  const RgbdFrame f = source->read(0);
  const SyntheticGroundTruth truth = dynamic_cast<const SyntheticSource&>(*source).groundTruth(0);
  ASSERT_EQ(truth.normals.type(), CV_32FC3);
  ASSERT_EQ(truth.planeLabels.type(), CV_16UC1);
  const RigidTransform& pose = *f.cameraToWorld;
  // Points of the table top clear of the objects on it, of the floor clear of the table and of
  // the back wall above it (synthetic_source.hpp).
  const ScenePlane floor{{0, -1, 0}, 0.0, {0.9, 0.0, 0.2}};
  const ScenePlane wall{{0, 0, -1}, 1.2, {0.0, -1.2, 1.2}};
  const ScenePlane probes[] = {kTableTop,
                               {kTableTop.normal, kTableTopY, {-0.45, kTableTopY, -0.3}},
                               {kTableTop.normal, kTableTopY, {0.0, kTableTopY, 0.3}},
                               {kTableTop.normal, kTableTopY, {0.5, kTableTopY, 0.3}},
                               floor,
                               wall};
  std::set<std::uint16_t> tableLabels, otherLabels;
  for (const ScenePlane& plane : probes) {
    const PlanePixel p = rayToPlane(f.depthIntrinsics, pose, plane);
    SCOPED_TRACE(::testing::Message() << "pixel " << p.pixel);
    ASSERT_TRUE(cv::Rect(0, 0, 320, 240).contains(p.pixel));
    EXPECT_NEAR(f.depth.at<float>(p.pixel), p.depth, 1e-4);  // metres
    EXPECT_NEAR(truth.depth.at<float>(p.pixel), p.depth, 1e-4);
    // The plane normal in the camera frame.
    const Eigen::Vector3d expected = pose.rotation().transpose() * plane.normal;
    const cv::Vec3f n = truth.normals.at<cv::Vec3f>(p.pixel);
    EXPECT_LT((Eigen::Vector3d(n[0], n[1], n[2]) - expected).norm(), 1e-5);
    const std::uint16_t label = truth.planeLabels.at<std::uint16_t>(p.pixel);
    EXPECT_GT(label, 0) << "a planar surface";
    (plane.offset == kTableTopY ? tableLabels : otherLabels).insert(label);
  }
  EXPECT_EQ(tableLabels.size(), 1u) << "one label for the whole table top";
  EXPECT_EQ(otherLabels.size(), 2u) << "floor and wall are two more planes";
  for (std::uint16_t label : otherLabels) EXPECT_EQ(tableLabels.count(label), 0u);
}

TEST(SyntheticSource, KinectNoiseStaysNearTheExactDepth) {
  auto source = openSource("synth://table?frames=1&width=320&height=240&seed=3");
  const RgbdFrame f = source->read(0);
  const cv::Mat exact = dynamic_cast<const SyntheticSource&>(*source).groundTruth(0).depth;
  // On the table top at ~2.3 m one disparity step of 1/8 px is z^2 / (8 f b) = 3 cm (f = 292.5
  // px, b = 7.5 cm); with the axial noise (~8 mm) a pixel stays within a few steps.
  const PlanePixel p = rayToPlane(f.depthIntrinsics, *f.cameraToWorld, kTableTop);
  double sum = 0.0;
  int valid = 0, changed = 0;
  for (int dv = -5; dv <= 5; ++dv) {
    for (int du = -5; du <= 5; ++du) {
      const cv::Point q = p.pixel + cv::Point(du, dv);
      const float z = f.depth.at<float>(q);
      if (!(z > 0)) continue;
      ++valid;
      sum += std::abs(z - exact.at<float>(q));
      if (z != exact.at<float>(q)) ++changed;
    }
  }
  ASSERT_GT(valid, 60);
  EXPECT_LT(sum / valid, 0.03);  // metres
  EXPECT_GT(changed, valid / 2);
}

TEST(SyntheticSource, BadSpecsNameTheKey) {
  const std::pair<const char*, const char*> cases[] = {
      {"synth://table?seed=abc", "seed"},       {"synth://table?seed=-1", "seed"},
      {"synth://table?frames=0", "frames"},     {"synth://table?frames=-3", "frames"},
      {"synth://table?frames=3x", "frames"},    {"synth://table?frames=99999999999", "frames"},
      {"synth://table?frames", "frames"},       {"synth://table?frames=", "frames"},
      {"synth://table?width=8", "width"},       {"synth://table?height=99999", "height"},
      {"synth://table?noise=kinect2", "noise"}, {"synth://table?colour=red", "colour"},
      {"synth://table?seed=1&seed=2", "seed"},  {"synth://chair", "chair"},
  };
  for (const auto& [spec, key] : cases) {
    SCOPED_TRACE(spec);
    try {
      openSource(spec);
      ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr(key));
      EXPECT_THAT(e.what(), ::testing::HasSubstr("expected"));
    }
  }
  SyntheticSourceOptions o;
  o.frames = 0;
  EXPECT_THROW(SyntheticSource{o}, PreconditionError);
  const SyntheticSource one(SyntheticSourceOptions{});
  EXPECT_THROW(one.groundTruth(30), PreconditionError);
}

TEST(SyntheticSource, WrittenSequenceReadsBackAsSevenScenes) {
  TempDir dir;
  auto source = openSource("synth://table?frames=2&width=160&height=120&seed=5");
  auto& synthetic = dynamic_cast<SyntheticSource&>(*source);
  writeSyntheticSequence(synthetic, dir.path().string());
  auto folder = openSource(dir.path().string());
  EXPECT_EQ(folder->info().format, "7scenes");
  EXPECT_EQ(*folder->info().frameCount, 2u);
  EXPECT_DOUBLE_EQ(folder->info().color.fx, 146.25);
  for (std::size_t i = 0; i < 2; ++i) {
    const RgbdFrame written = folder->read(i), generated = source->read(i);
    // Millimetre PNGs: half a millimetre of rounding.
    EXPECT_LE(cv::norm(written.depth, generated.depth, cv::NORM_INF), 0.0005 + 1e-6);
    EXPECT_EQ(cv::norm(written.color, generated.color, cv::NORM_INF), 0.0);
    EXPECT_LT(
        (written.cameraToWorld->matrix() - generated.cameraToWorld->matrix()).cwiseAbs().maxCoeff(),
        1e-9);
    const auto stored = readSyntheticGroundTruth(dir.path().string(), i);
    ASSERT_TRUE(stored);
    const SyntheticGroundTruth truth = synthetic.groundTruth(i);
    EXPECT_EQ(cv::norm(stored->normals, truth.normals, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(stored->planeLabels, truth.planeLabels, cv::NORM_INF), 0.0);
  }
  EXPECT_FALSE(readSyntheticGroundTruth(dir.path().string(), 2));
}

}  // namespace
}  // namespace geomr
