// The four conditioning stages in order, on real frames.

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/conditioning/edge_refinement.hpp"
#include "geomr/core/error.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

TEST(DepthConditioner, RegisteredSevenScenesFrame) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  DepthConditioner conditioner;
  const ConditionedFrame out = conditioner.process(frame);
  // Registered and fully inside the field of view: no crop, same intrinsics.
  EXPECT_EQ(out.crop, cv::Rect(0, 0, 640, 480));
  EXPECT_EQ(out.intrinsics, frame.colorIntrinsics);
  ASSERT_EQ(out.depth.type(), CV_32FC1);
  ASSERT_EQ(out.depth.size(), cv::Size(640, 480));
  // Filling adds valid pixels, never removes any.
  const int before = cv::countNonZero(frame.depth > 0.0f);
  const int after = cv::countNonZero(out.depth > 0.0f);
  EXPECT_GT(after, before);
  // Edge refinement relabels the few measured pixels it moves to the other side of a jump.
  const cv::Mat validity = out.validity();
  const int measured = cv::countNonZero(validity == 255);
  EXPECT_LE(measured, before);
  EXPECT_GT(measured, before * 97 / 100);  // pixels within 8 px of a jump: a few per cent
  EXPECT_EQ(cv::countNonZero(validity == 128), after - measured);
  EXPECT_EQ(cv::countNonZero(validity == 0), 640 * 480 - after);
  // Smoothing moves measured depth by at most a few centimetres (Kinect noise + edges).
  cv::Mat diff;
  cv::absdiff(out.depth, frame.depth, diff);
  const double meanShift = cv::mean(diff, validity == 255)[0];
  EXPECT_LT(meanShift, 0.01) << "metres";
  EXPECT_GT(meanShift, 0.0);
  const auto& t = out.timings;
  EXPECT_GE(t.totalMs, t.mapMs + t.cropMs + t.refineMs + t.fillMs + t.filterMs - 1e-6);
  EXPECT_GT(t.refineMs, 0.0);
}

TEST(DepthConditioner, NyuFrameIsMappedAndCropped) {
  const RgbdFrame frame = openSource(test::dataPath("rgbd/single/nyu"))->read(0);
  DepthConditioner conditioner;
  const ConditionedFrame out = conditioner.process(frame);
  // The depth camera sees less than the colour camera: the crop is strictly inside.
  EXPECT_LT(out.crop.area(), 640 * 480);
  EXPECT_GT(out.crop.area(), 640 * 480 / 2);
  EXPECT_EQ(out.depth.size(), out.crop.size());
  EXPECT_EQ(out.color.size(), out.crop.size());
  EXPECT_DOUBLE_EQ(out.intrinsics.cx, frame.colorIntrinsics.cx - out.crop.x);
  EXPECT_DOUBLE_EQ(out.intrinsics.fx, frame.colorIntrinsics.fx);
  EXPECT_GT(cv::countNonZero(out.depth > 0.0f), out.crop.area() * 8 / 10);
  ASSERT_TRUE(conditioner.crop());
  EXPECT_EQ(*conditioner.crop(), out.crop);  // kept for the next frames
  // The single frame's pose is the depth camera's (identity); the conditioned frame, in the colour
  // grid, carries the colour camera's: depthToColor^-1.
  ASSERT_TRUE(out.cameraToWorld);
  EXPECT_TRUE(out.cameraToWorld->matrix().isApprox(frame.depthToColor.inverse().matrix(), 1e-12));
  EXPECT_GT(out.cameraToWorld->translation().norm(), 0.01);  // metres: NYU's real baseline
}

// A colour camera with NYU-like lens distortion looking at the plane z - 0.3 x = 2 m (depth camera
// frame) with bright dots on it. Conditioning replaces the colour camera by its pinhole camera:
// the dots must sit at their pinhole projections and the depth must be the plane's along the
// pinhole rays. OpenCV's projectPoints draws the distorted image (the reference lens model).
TEST(DepthConditioner, DistortedColourCameraBecomesItsPinholeCamera) {
  CameraIntrinsics pinhole;
  pinhole.width = 640;
  pinhole.height = 480;
  pinhole.fx = pinhole.fy = 525.0;
  pinhole.cx = 319.5;
  pinhole.cy = 239.5;
  RgbdFrame frame;
  frame.depthIntrinsics = pinhole;
  frame.colorIntrinsics = pinhole;
  frame.colorIntrinsics.distortion = {0.2, -0.4, 0.001, -0.001, 0.0};
  const Eigen::Vector3d baseline(0.025, 0.0, 0.0);  // metres, depth to colour
  frame.depthToColor = RigidTransform(Eigen::Matrix3d::Identity(), baseline);
  const auto planeDepth = [](double rayX, double offset) { return offset / (1.0 - 0.3 * rayX); };
  frame.depth = cv::Mat(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      frame.depth.at<float>(v, u) =
          static_cast<float>(planeDepth((u - pinhole.cx) / pinhole.fx, 2.0));
    }
  }
  // Dots: points of the plane in the colour frame, on a grid of pinhole pixels.
  const double colourOffset = 2.0 - 0.3 * baseline.x();  // z - 0.3 x in the colour frame
  std::vector<cv::Point3d> points;
  std::vector<cv::Point2d> pinholePixels;
  for (int gv = 60; gv <= 420; gv += 90) {
    for (int gu = 60; gu <= 580; gu += 130) {
      const double rx = (gu - pinhole.cx) / pinhole.fx, ry = (gv - pinhole.cy) / pinhole.fy;
      const double z = planeDepth(rx, colourOffset);
      points.emplace_back(rx * z, ry * z, z);
      pinholePixels.emplace_back(gu, gv);
    }
  }
  std::vector<cv::Point2d> distortedPixels;
  const cv::Matx33d k(pinhole.fx, 0, pinhole.cx, 0, pinhole.fy, pinhole.cy, 0, 0, 1);
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k,
                    frame.colorIntrinsics.distortion, distortedPixels);
  cv::Mat grey(480, 640, CV_32FC1, cv::Scalar(0));
  for (const cv::Point2d& d : distortedPixels) {
    for (int v = std::max(0, int(d.y) - 6); v <= std::min(479, int(d.y) + 6); ++v) {
      for (int u = std::max(0, int(d.x) - 6); u <= std::min(639, int(d.x) + 6); ++u) {
        const double r2 = (u - d.x) * (u - d.x) + (v - d.y) * (v - d.y);
        grey.at<float>(v, u) += static_cast<float>(250.0 * std::exp(-r2 / (2.0 * 1.5 * 1.5)));
      }
    }
  }
  grey.convertTo(grey, CV_8UC1);
  cv::cvtColor(grey, frame.color, cv::COLOR_GRAY2RGB);

  DepthConditionerOptions o;
  o.crop = false;
  o.fillHoles = false;
  o.smooth = false;
  const ConditionedFrame out = DepthConditioner(o).process(frame);
  EXPECT_FALSE(out.intrinsics.hasDistortion());
  EXPECT_EQ(out.intrinsics, pinhole);

  double largestLensShift = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    largestLensShift = std::max(largestLensShift, cv::norm(distortedPixels[i] - pinholePixels[i]));
    const cv::Rect window(int(pinholePixels[i].x) - 5, int(pinholePixels[i].y) - 5, 11, 11);
    cv::Mat patch;
    cv::extractChannel(out.color(window), patch, 0);
    const cv::Moments m = cv::moments(patch);
    ASSERT_GT(m.m00, 0.0) << "no dot near pinhole pixel " << pinholePixels[i];
    const cv::Point2d centroid(window.x + m.m10 / m.m00, window.y + m.m01 / m.m00);
    EXPECT_LT(cv::norm(centroid - pinholePixels[i]), 0.25) << "pixels, dot " << i;
  }
  EXPECT_GT(largestLensShift, 5.0) << "pixels: the lens must matter for this test to mean anything";

  double sumError = 0.0;
  int valid = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const float z = out.depth.at<float>(v, u);
      if (z <= 0.0f) continue;
      sumError += std::abs(z - planeDepth((u - pinhole.cx) / pinhole.fx, colourOffset));
      ++valid;
    }
  }
  ASSERT_GT(valid, 640 * 480 * 9 / 10);
  EXPECT_LT(sumError / valid, 1e-3) << "metres, mean depth error along the pinhole rays";
}

TEST(DepthConditioner, ExplicitCropAndStagesOff) {
  const RgbdFrame frame = openSource(test::sevenScenesDir())->read(1);
  DepthConditionerOptions o;
  o.cropRect = cv::Rect(40, 30, 560, 420);
  o.refineEdges = false;
  o.fillHoles = false;
  o.smooth = false;
  const ConditionedFrame out = DepthConditioner(o).process(frame);
  EXPECT_EQ(out.crop, *o.cropRect);
  EXPECT_DOUBLE_EQ(out.intrinsics.cx, 320.0 - 40.0);
  // With refinement, filling and smoothing off the depth is the input's, cropped.
  EXPECT_EQ(cv::norm(out.depth, frame.depth(*o.cropRect), cv::NORM_INF), 0.0);
}

TEST(DepthConditioner, BadFrames) {
  RgbdFrame frame = openSource(test::sevenScenesDir())->read(0);
  DepthConditioner conditioner;
  RgbdFrame noDepth = frame;
  noDepth.depth = cv::Mat();
  EXPECT_THROW(conditioner.process(noDepth), InputError);
  RgbdFrame mismatched = frame;
  cv::resize(frame.depth, mismatched.depth, cv::Size(320, 240), 0, 0, cv::INTER_NEAREST);
  EXPECT_THROW(conditioner.process(mismatched), PreconditionError);  // depth off its intrinsics
  RgbdFrame grey = frame;
  grey.color = cv::Mat(frame.color.size(), CV_8UC1, cv::Scalar(128));
  EXPECT_THROW(conditioner.process(grey), PreconditionError);  // colour not CV_8UC3
  RgbdFrame badFocal = frame;
  badFocal.colorIntrinsics.fx = std::nan("");
  EXPECT_THROW(conditioner.process(badFocal), InputError);
  RgbdFrame allInvalid = frame;
  allInvalid.depth = cv::Mat::zeros(frame.depth.size(), CV_32FC1);
  const ConditionedFrame out = DepthConditioner().process(allInvalid);
  EXPECT_EQ(cv::countNonZero(out.depth), 0);
  DepthConditionerOptions bad;
  bad.cropCoverage = 0.0;
  EXPECT_THROW(DepthConditioner{bad}, PreconditionError);
  DepthConditionerOptions badRadius;
  badRadius.refinement.radius = 0;
  EXPECT_THROW(DepthConditioner{badRadius}, PreconditionError);
  DepthConditionerOptions badGradient;
  badGradient.refinement.minGradient = std::nan("");
  EXPECT_THROW(DepthConditioner{badGradient}, PreconditionError);
}

// Edge refinement (docs/design.md section 3 step 2b) on a synthetic scene of 96 x 64 pixels: a
// foreground surface (about 1 m, tilted so every pixel's depth is distinct) left of a background
// (about 2 m), and a colour image whose dark/bright boundary lies between columns 47 and 48.
struct StepEdgeScene {
  static constexpr int kWidth = 96, kHeight = 64, kColourEdge = 48;  // first bright column
  cv::Mat depth = cv::Mat(kHeight, kWidth, CV_32FC1);
  cv::Mat label = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(kDepthMeasured));
  cv::Mat color = cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 40, 40));

  static float foreground(int u, int v) { return 1.0f + 0.001f * u + 0.0007f * v; }
  static float background(int u, int v) { return 2.0f + 0.002f * u - 0.0005f * v; }

  /// `depthEdge`: the first background column of the depth; `gap` invalid columns before it.
  StepEdgeScene(int depthEdge, int gap = 0) {
    for (int v = 0; v < kHeight; ++v) {
      for (int u = 0; u < kWidth; ++u) {
        depth.at<float>(v, u) = u < depthEdge - gap ? foreground(u, v)
                                : u < depthEdge     ? 0.0f
                                                    : background(u, v);
        if (u >= depthEdge - gap && u < depthEdge) label.at<uchar>(v, u) = kDepthShadow;
      }
    }
    color.colRange(kColourEdge, kWidth).setTo(cv::Scalar(200, 180, 160));
    // Texture far inside both surfaces (over 2 radii from the edges): strong colour edges with no
    // depth jump near them.
    for (int v = 8; v < kHeight; v += 12) {
      color(cv::Rect(4, v, 16, 4)).setTo(cv::Scalar(255, 255, 255));
      color(cv::Rect(80, v, 12, 4)).setTo(cv::Scalar(0, 0, 0));
    }
  }

  /// The first background (about 2 m) column of row v of `d`, -1 if none.
  static int firstBackground(const cv::Mat& d, int v) {
    for (int u = 0; u < d.cols; ++u) {
      if (d.at<float>(v, u) > 1.5f) return u;
    }
    return -1;
  }
};

bool bitwiseEqual(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         cv::norm(a != b, cv::NORM_INF) == 0.0;  // NaN-free here: compares every value exactly
}

TEST(EdgeRefinement, BoundaryMovesOntoTheColourEdge) {
  // Foreground 3 px too wide (Kinect fattening), 3 px too narrow, and 3 px short of the edge
  // across a 2 px depth shadow.
  for (const auto& [depthEdge, gap] : {std::pair{51, 0}, std::pair{45, 0}, std::pair{51, 2}}) {
    StepEdgeScene scene(depthEdge, gap);
    const cv::Mat before = scene.depth.clone();
    const int changed = refineDepthEdges(scene.depth, scene.label, scene.color);
    EXPECT_GT(changed, 0);
    for (int v = 1; v + 1 < StepEdgeScene::kHeight; ++v) {
      const int edge = StepEdgeScene::firstBackground(scene.depth, v);
      EXPECT_NEAR(edge, StepEdgeScene::kColourEdge, 1)
          << "row " << v << ", depth edge at " << depthEdge << ", gap " << gap;
      for (int u = 0; u < StepEdgeScene::kWidth; ++u) {
        const float z = scene.depth.at<float>(v, u), z0 = before.at<float>(v, u);
        if (z == z0) continue;
        // A refined pixel holds the depth of the nearest pixel of its side on its row: the
        // foreground's last or the background's first measured pixel, never a mix.
        const bool isForeground = z == StepEdgeScene::foreground(depthEdge - gap - 1, v);
        const bool isBackground = z == StepEdgeScene::background(depthEdge, v);
        EXPECT_TRUE(isForeground || isBackground) << "pixel " << u << ", " << v << ": " << z;
        EXPECT_EQ(scene.label.at<uchar>(v, u), kDepthFilled);
      }
    }
  }
}

TEST(EdgeRefinement, InteriorsAreUnchangedBitForBit) {
  StepEdgeScene scene(51);
  const cv::Mat before = scene.depth.clone();
  refineDepthEdges(scene.depth, scene.label, scene.color);
  const EdgeRefinementOptions o;
  // Only pixels within the radius of the depth edge (between columns 50 and 51) may change.
  const cv::Rect left(0, 0, 51 - o.radius - 1, StepEdgeScene::kHeight);
  const cv::Rect right(51 + o.radius + 1, 0, StepEdgeScene::kWidth - 51 - o.radius - 1,
                       StepEdgeScene::kHeight);
  EXPECT_TRUE(bitwiseEqual(scene.depth(left), before(left)));
  EXPECT_TRUE(bitwiseEqual(scene.depth(right), before(right)));
  EXPECT_TRUE(bitwiseEqual(scene.depth.row(0), before.row(0)));
  EXPECT_TRUE(bitwiseEqual(scene.depth.row(StepEdgeScene::kHeight - 1),
                           before.row(StepEdgeScene::kHeight - 1)));
}

TEST(EdgeRefinement, DepthEdgeWithoutColourEdgeIsUnchanged) {
  StepEdgeScene scene(51);
  scene.color.setTo(cv::Scalar(120, 90, 60));  // no colour edge anywhere
  const cv::Mat depth = scene.depth.clone(), label = scene.label.clone();
  EXPECT_EQ(refineDepthEdges(scene.depth, scene.label, scene.color), 0);
  EXPECT_TRUE(bitwiseEqual(scene.depth, depth));
  EXPECT_TRUE(bitwiseEqual(scene.label, label));
  // A colour edge farther than the radius from the depth edge is not "nearby" either.
  StepEdgeScene far(StepEdgeScene::kColourEdge + EdgeRefinementOptions{}.radius + 2);
  const cv::Mat farDepth = far.depth.clone();
  EXPECT_EQ(refineDepthEdges(far.depth, far.label, far.color), 0);
  EXPECT_TRUE(bitwiseEqual(far.depth, farDepth));
}

TEST(EdgeRefinement, BadArguments) {
  StepEdgeScene scene(51);
  cv::Mat small = scene.color(cv::Rect(0, 0, 10, 10)).clone();
  EXPECT_THROW(refineDepthEdges(scene.depth, scene.label, small), PreconditionError);
  EdgeRefinementOptions o;
  o.maxGap = -1;
  EXPECT_THROW(refineDepthEdges(scene.depth, scene.label, scene.color, o), PreconditionError);
}

}  // namespace
}  // namespace geomr
