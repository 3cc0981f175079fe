// MixedRealityPipeline: stage switches, every-N scheduling of the slow stages, the geometry of
// what it returns, and differential rendering of an empty virtual scene leaving the camera image
// as it was (docs/design.md section 7).

#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/pipeline/mixed_reality_pipeline.hpp"
#include "geomr/sources/frame_source.hpp"
#include "render_test_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

/// The first `count` frames of the bundled 7-Scenes sequence (640 x 480 Kinect v1, with poses).
std::vector<RgbdFrame> sevenScenes(std::size_t count) {
  std::unique_ptr<FrameSource> source = openSource(test::sevenScenesDir());
  std::vector<RgbdFrame> frames;
  for (std::size_t i = 0; i < count; ++i) frames.push_back(source->read(i));
  return frames;
}

/// A registered RGB-D frame of the plane {p : n.p = d} seen by test::smallCamera(320, 240).
RgbdFrame planeRgbd(const Eigen::Vector3d& normal, double d) {
  const CameraIntrinsics k = test::smallCamera(320, 240);
  const test::PlaneFrame plane = test::planeFrame(k, normal, d);
  RgbdFrame f;
  f.color = plane.color;
  f.depth = plane.depth;
  f.colorIntrinsics = k;
  f.depthIntrinsics = k;
  return f;
}

MixedRealityPipelineOptions noRendering() {
  MixedRealityPipelineOptions o;
  o.stages.render = false;
  return o;
}

double angleDeg(const cv::Vec3f& a, const Eigen::Vector3d& b) {
  const double c = (a[0] * b.x() + a[1] * b.y() + a[2] * b.z()) / std::sqrt(a.dot(a));
  return std::acos(std::min(1.0, std::max(-1.0, c))) * 180.0 / M_PI;
}

TEST(MixedRealityPipeline, WithoutRenderingGivesConditionedDepthAndNormalsButNoComposite) {
  const RgbdFrame frame = sevenScenes(1)[0];
  MixedRealityPipeline pipeline(test::glContext(), noRendering());
  const FrameResult r = pipeline.process(frame);
  EXPECT_FALSE(r.render);
  EXPECT_FALSE(r.cpuMs.renderMs);
  ASSERT_TRUE(r.cpuMs.conditionMs && r.cpuMs.normalsMs);
  const ConditionedFrame& c = r.conditioned;
  ASSERT_EQ(c.depth.type(), CV_32FC1);
  EXPECT_EQ(c.depth.cols, c.intrinsics.width);
  EXPECT_EQ(c.depth.rows, c.intrinsics.height);
  // Measured pixels stay near the raw depth (same pixel after the crop; 7-Scenes' depth is
  // taken as registered): the guided filter smooths millimetre noise, it does not move surfaces.
  double sum = 0.0;
  int measured = 0;
  for (int v = 0; v < c.depth.rows; ++v) {
    for (int u = 0; u < c.depth.cols; ++u) {
      const float raw = frame.depth.at<float>(v + c.crop.y, u + c.crop.x);
      if (c.label.at<std::uint8_t>(v, u) != kDepthMeasured || raw <= 0.0f) continue;
      sum += std::abs(c.depth.at<float>(v, u) - raw);
      ++measured;
    }
  }
  ASSERT_GT(measured, 100000);
  EXPECT_LT(sum / measured, 0.01) << "metres";
  // Normals: unit length and facing the camera (n . ray < 0) wherever they are valid.
  ASSERT_TRUE(r.normals);
  const cv::Mat& n = r.normals->normals;
  ASSERT_EQ(n.type(), CV_32FC3);
  int valid = 0, facing = 0;
  for (int v = 0; v < n.rows; v += 2) {
    for (int u = 0; u < n.cols; u += 2) {
      const cv::Vec3f nv = n.at<cv::Vec3f>(v, u);
      if (nv.dot(nv) == 0.0f) continue;
      ++valid;
      const Eigen::Vector3d ray = test::pixelRay(c.intrinsics, u, v);
      const bool unit = std::abs(std::sqrt(nv.dot(nv)) - 1.0f) < 1e-4f;
      if (unit && nv[0] * ray.x() + nv[1] * ray.y() + nv[2] * ray.z() < 0.0) ++facing;
    }
  }
  EXPECT_GT(valid, 20000);
  EXPECT_GT(facing, 0.99 * valid);
  EXPECT_GE(r.normals->planes.planes.size(), 1u);  // the kitchen table at least
}

TEST(MixedRealityPipeline, NormalsOfAPlaneAreThePlaneNormal) {
  // A plane tilted 30 degrees about x, 1.5 m along the optical axis.
  const Eigen::Vector3d up =
      Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()) * Eigen::Vector3d(0, 0, -1);
  MixedRealityPipeline pipeline(test::glContext(), noRendering());
  const FrameResult r = pipeline.process(planeRgbd(up, -1.5));
  ASSERT_TRUE(r.normals);
  const cv::Mat& n = r.normals->normals;
  int valid = 0, within = 0;
  for (int v = 8; v < n.rows - 8; ++v) {
    for (int u = 8; u < n.cols - 8; ++u) {
      const cv::Vec3f nv = n.at<cv::Vec3f>(v, u);
      if (nv.dot(nv) == 0.0f) continue;
      ++valid;
      if (angleDeg(nv, up) < 1.0) ++within;  // noise-free depth: exact up to float rounding
    }
  }
  ASSERT_GT(valid, 0.9 * (n.rows - 16) * (n.cols - 16));
  EXPECT_GT(within, 0.99 * valid);
}

/// Per-pixel largest channel difference of two CV_8UC3 images, display levels.
cv::Mat levelDifference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff, out;
  cv::absdiff(a, b, diff);
  cv::Mat channels[3];
  cv::split(diff, channels);
  cv::max(channels[0], channels[1], out);
  cv::max(out, channels[2], out);
  return out;
}

TEST(PlaneSelector, PicksTheLowestUpFacingPlaneTheLargestAndRanks) {
  PlaneDetection d;
  Plane wall, table, floor;
  wall.normal = {0.0, 0.0, -1.0};  // facing the camera
  wall.offset = 2.5;
  table.normal = Eigen::Vector3d(0.0, -1.0, -0.2).normalized();  // up, 11 degrees off
  table.offset = 0.4;
  floor.normal = Eigen::Vector3d(0.0, -1.0, 0.0);
  floor.offset = 1.2;
  d.planes = {wall, table, floor};  // sorted by inliers
  EXPECT_EQ(selectPlane(d, {PlaneSelector::Kind::Ground}), 2);
  EXPECT_EQ(selectPlane(d, {PlaneSelector::Kind::Largest}), 0);
  EXPECT_EQ(selectPlane(d, {PlaneSelector::Kind::Rank, 1}), 1);
  EXPECT_EQ(selectPlane(d, {PlaneSelector::Kind::Rank, 3}), -1);
  d.planes = {wall};
  EXPECT_EQ(selectPlane(d, {PlaneSelector::Kind::Ground}), -1);  // nothing faces up
  EXPECT_THROW(selectPlane(d, {PlaneSelector::Kind::Rank, -1}), PreconditionError);
}

/// A relit red material on `plane: ground` turns the floor red in every frame and leaves the
/// wall above it as the camera saw it. A strip without depth cuts the floor in two: only the
/// larger part (the plane region is the largest connected part of its pixels) turns red.
TEST(MixedRealityPipeline, PlaneRegionsGetTheirMaterialOnTheSelectedPlaneOnly) {
  const CameraIntrinsics k = test::smallCamera(320, 240);
  const test::PlaneFrame floor = test::planeFrame(k, {0.0, -1.0, 0.0}, -0.5);  // y = 0.5 m
  const test::PlaneFrame wall = test::planeFrame(k, {0.0, 0.0, -1.0}, -2.0);   // z = 2 m
  RgbdFrame f;
  f.colorIntrinsics = f.depthIntrinsics = k;
  f.color = wall.color.clone();
  f.depth = wall.depth.clone();
  // The nearer surface wins: the floor below the horizon line where it is closer than the wall.
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      const float zf = floor.depth.at<float>(v, u);
      if (zf > 0.0f && zf < f.depth.at<float>(v, u)) f.depth.at<float>(v, u) = zf;
    }
  constexpr int kGapBegin = 216, kGapEnd = 248;  // floor columns [0, 216) and [248, 320)
  for (int v = 0; v < k.height; ++v)
    for (int u = kGapBegin; u < kGapEnd; ++u)
      if (floor.depth.at<float>(v, u) > 0.0f && floor.depth.at<float>(v, u) < 2.0f)
        f.depth.at<float>(v, u) = 0.0f;
  MixedRealityScene scene;
  RealRegion ground;
  ground.plane = PlaneSelector{PlaneSelector::Kind::Ground};
  ground.material.relight = true;
  ground.material.material.baseColor = {1.0f, 0.0f, 0.0f};
  scene.regions = {ground};
  MixedRealityPipelineOptions o;
  o.conditioning.crop = false;  // pixel (u, v) stays pixel (u, v)
  o.conditioning.fillHoles = false;
  MixedRealityPipeline pipeline(test::glContext(), o, scene);
  for (int frame = 0; frame < 2; ++frame) {
    const FrameResult r = pipeline.process(f);
    ASSERT_TRUE(r.render && r.normals);
    int floorPixels = 0, floorRed = 0, smallPixels = 0, smallKept = 0, wallPixels = 0, wallKept = 0;
    for (int v = 4; v < k.height - 4; ++v) {
      for (int u = 4; u < k.width - 4; ++u) {
        const float z = r.conditioned.depth.at<float>(v, u);
        if (!(z > 0.0f)) continue;
        const cv::Vec3b got = r.render->image.at<cv::Vec3b>(v, u);
        const cv::Vec3b cam = r.conditioned.color.at<cv::Vec3b>(v, u);
        const bool onFloor = std::abs(z - floor.depth.at<float>(v, u)) < 1e-4f &&
                             std::abs(z - wall.depth.at<float>(v, u)) > 0.05f;
        const bool onWall = std::abs(z - wall.depth.at<float>(v, u)) < 1e-4f &&
                            std::abs(z - floor.depth.at<float>(v, u)) > 0.05f;
        if (onFloor && u < kGapBegin) {
          ++floorPixels;
          floorRed += got[1] + 20 < cam[1] ? 1 : 0;  // green (and blue) gone
        } else if (onFloor && u >= kGapEnd + 4) {
          ++smallPixels;
          smallKept += std::abs(got[1] - cam[1]) <= 1 ? 1 : 0;
        } else if (onWall) {
          ++wallPixels;
          wallKept += std::abs(got[1] - cam[1]) <= 1 ? 1 : 0;
        }
      }
    }
    ASSERT_GT(floorPixels, 1000);
    ASSERT_GT(wallPixels, 1000);
    EXPECT_GT(floorRed, 0.95 * floorPixels) << "frame " << frame;
    EXPECT_GT(wallKept, 0.95 * wallPixels) << "frame " << frame;
    ASSERT_GT(smallPixels, 200);
    EXPECT_GT(smallKept, 0.95 * smallPixels) << "frame " << frame;
  }
}

TEST(MixedRealityPipeline, NoVirtualChangeLeavesTheCameraImage) {
  // Differential rendering of nothing changes nothing: without virtual objects, manipulations or
  // lights every real pixel keeps the camera colour. Tolerance: the 8-bit round trip through the
  // inverse and forward tone curve, one display level.
  MixedRealityPipeline pipeline(test::glContext());
  const FrameResult r = pipeline.process(sevenScenes(1)[0]);
  ASSERT_TRUE(r.render);
  ASSERT_EQ(r.render->image.size(), r.conditioned.color.size());
  const cv::Mat diff = levelDifference(r.render->image, r.conditioned.color);
  double maxDiff = 0.0;
  cv::minMaxLoc(diff, nullptr, &maxDiff);
  EXPECT_LE(maxDiff, 1.0) << "display levels";
  EXPECT_TRUE(r.cpuMs.renderMs);
  EXPECT_FALSE(r.render->gpuMs.empty());
}

TEST(MixedRealityPipeline, HalfRenderScaleGivesTheCameraImageAtHalfSize) {
  // renderScale 0.5: the composite of an empty scene is the area-averaged camera image at half
  // the conditioned size (rounded as CameraIntrinsics::scaled() rounds); tolerance one display
  // level, as at full size.
  MixedRealityPipelineOptions o;
  o.renderScale = 0.5;
  MixedRealityPipeline pipeline(test::glContext(), o);
  const FrameResult r = pipeline.process(sevenScenes(1)[0]);
  ASSERT_TRUE(r.render);
  const cv::Size half(static_cast<int>(std::lround(r.conditioned.color.cols * 0.5)),
                      static_cast<int>(std::lround(r.conditioned.color.rows * 0.5)));
  ASSERT_EQ(r.render->image.size(), half);
  cv::Mat expected;
  cv::resize(r.conditioned.color, expected, half, 0, 0, cv::INTER_AREA);
  double maxDiff = 0.0;
  cv::minMaxLoc(levelDifference(r.render->image, expected), nullptr, &maxDiff);
  EXPECT_LE(maxDiff, 1.0) << "display levels";
}

TEST(MixedRealityPipeline, NoVirtualChangeUnderAShadowingLightLeavesTheCameraImage) {
  // Real casters darken the ratio's numerator and denominator alike (docs/design.md section 7),
  // so a shadowing light without virtual casters leaves the camera image too. Tolerance: one
  // display level on 99 % of the pixels; the rest lie on depth edges, where the G-Buffer's normal
  // of the real surface and the input normal of the ratio's denominator differ (measured: 0.3 %
  // of the pixels of this frame, up to 26 levels).
  MixedRealityScene scene;
  Light sun;
  sun.type = Light::Type::Directional;
  sun.direction = Eigen::Vector3f(0.3f, 1.0f, 0.2f).normalized();
  sun.intensity = 3.0f;
  sun.shadows = true;
  scene.scene.lights.push_back(sun);
  MixedRealityPipeline pipeline(test::glContext(), {}, scene);
  const FrameResult r = pipeline.process(sevenScenes(1)[0]);
  ASSERT_TRUE(r.render);
  const cv::Mat diff = levelDifference(r.render->image, r.conditioned.color);
  EXPECT_GT(cv::countNonZero(diff <= 1), 0.99 * diff.total());
  EXPECT_LT(cv::mean(diff)[0], 0.5) << "display levels";
}

MixedRealityScene estimatedLightScene() {
  MixedRealityScene scene;
  Light sun;
  sun.type = Light::Type::Directional;
  sun.intensity = 1.5f;
  scene.scene.lights.push_back(sun);
  scene.estimatedLights = {0};
  return scene;
}

TEST(MixedRealityPipeline, SlowStagesRunEveryNFrames) {
  // K = 7 frames: the probe is refiltered on frames 0, 3, 6 (every 3), the main light fitted on
  // frames 0, 2, 4, 6 (every 2); the estimate itself takes every frame.
  MixedRealityPipelineOptions o = noRendering();
  o.lightEstimationEvery = 2;
  EstimatedEnvironmentOptions env;
  env.estimator.method = EnvironmentMethod::SingleImage;
  env.estimator.faceSize = 16;
  env.refilterEvery = 3;
  o.estimatedEnvironment = env;
  MixedRealityPipeline pipeline(test::glContext(), o, estimatedLightScene());
  std::vector<std::size_t> refiltered, fitted;
  std::size_t environmentRuns = 0;
  for (const RgbdFrame& frame : sevenScenes(7)) {
    const FrameResult r = pipeline.process(frame);
    if (r.probeRefilter) refiltered.push_back(r.frameNumber);
    if (r.cpuMs.lightEstimationMs) fitted.push_back(r.frameNumber);
    if (r.cpuMs.environmentMs) ++environmentRuns;
    EXPECT_EQ(r.light.has_value(), r.cpuMs.lightEstimationMs.has_value()) << r.frameNumber;
  }
  EXPECT_EQ(refiltered, (std::vector<std::size_t>{0, 3, 6}));
  EXPECT_EQ(fitted, (std::vector<std::size_t>{0, 2, 4, 6}));
  EXPECT_EQ(environmentRuns, 7u);
  EXPECT_EQ(pipeline.scene().environment.source, Environment::Source::Maps);
}

TEST(MixedRealityPipeline, EstimatedLightIsAnchoredToTheConstantAmbient) {
  // E = pi (b / a) L_ambient (light_estimation.hpp) with L_ambient the constant environment's
  // radiance times its intensity, and the light's own intensity as a factor.
  MixedRealityScene scene = estimatedLightScene();
  scene.scene.environment.source = Environment::Source::Constant;
  scene.scene.environment.radiance = Eigen::Vector3f(0.3f, 0.3f, 0.3f);
  scene.scene.environment.intensity = 2.0f;
  MixedRealityPipeline pipeline(test::glContext(), noRendering(), scene);
  const FrameResult r = pipeline.process(sevenScenes(1)[0]);
  ASSERT_TRUE(r.light);
  const LightEstimate& e = r.light->estimate;
  ASSERT_GT(e.a, 1e-6f);
  EXPECT_NEAR(r.light->ambientRadiance, 0.6f, 1e-6f);
  EXPECT_NEAR(r.light->intensity, 1.5 * M_PI * e.b / e.a * 0.6, 1e-4 * r.light->intensity);
  const Light& applied = pipeline.scene().lights[0];
  EXPECT_FLOAT_EQ(applied.intensity, r.light->intensity);
  EXPECT_NEAR((applied.direction + e.towardsLight).norm(), 0.0f, 1e-6f);  // travels away from it
  EXPECT_NEAR(e.towardsLight.norm(), 1.0f, 1e-5f);
}

TEST(MixedRealityPipeline, SwitchedOffStagesDoNotRun) {
  MixedRealityPipelineOptions o = noRendering();
  o.stages.lightEstimation = false;
  MixedRealityPipeline pipeline(test::glContext(), o, estimatedLightScene());
  const FrameResult r = pipeline.process(sevenScenes(1)[0]);
  EXPECT_FALSE(r.cpuMs.lightEstimationMs);
  EXPECT_FALSE(r.light);
  EXPECT_FALSE(r.cpuMs.environmentMs);  // no estimated environment configured
  EXPECT_FLOAT_EQ(pipeline.scene().lights[0].intensity, 1.5f);  // the scene's own value

  // Stage by stage: rendering a frame that has no normals yet is a caller error.
  MixedRealityPipeline staged(test::glContext());
  FrameResult f = staged.condition(sevenScenes(1)[0]);
  EXPECT_FALSE(f.normals);
  EXPECT_THROW(staged.render(f), PreconditionError);
  staged.computeNormals(f);
  staged.render(f);
  ASSERT_TRUE(f.render);
  EXPECT_EQ(f.render->image.size(), f.conditioned.color.size());
}

TEST(MixedRealityPipeline, TrackedPosesOfAnUnposedSequenceFollowTheTruth) {
  // A synthetic orbit with Kinect v1 noise (1.4 degrees and about 4 cm per frame), its poses
  // removed after the first (which places the world frame). The depth camera sits 2.5 cm to the
  // left of the colour camera: the conditioned (colour) pose must be the tracked depth pose times
  // depthToColor^-1. Truth: the synthetic camera path, never the tracker.
  auto source = openSource("synth://table?seed=3&frames=30&width=320&height=240");
  const RigidTransform depthToColor(Eigen::Matrix3d::Identity(), {0.025, 0.0, 0.0});
  MixedRealityPipelineOptions o = noRendering();
  o.stages.lightEstimation = false;
  o.tracking = CameraTrackerOptions{};
  MixedRealityPipeline pipeline(test::glContext(), o);
  constexpr double kRadToDeg = 180.0 / M_PI;
  for (std::size_t i = 0; i < 12; ++i) {
    RgbdFrame frame = source->read(i);
    const RigidTransform truth = *frame.cameraToWorld;
    frame.depthToColor = depthToColor;
    if (i > 0) frame.cameraToWorld.reset();
    const FrameResult r = pipeline.process(frame);
    ASSERT_TRUE(r.tracking && r.cpuMs.trackingMs && r.cpuMs.fusionMs) << "frame " << i;
    ASSERT_FALSE(r.tracking->lost) << "frame " << i << ": " << r.tracking->lostReason;
    EXPECT_DOUBLE_EQ(*r.cpuMs.fusionMs, r.tracking->integrateMs);
    const RigidTransform& depthPose = r.tracking->cameraToWorld;
    EXPECT_LT(RigidTransform::translationDistance(depthPose, truth), 0.01) << "frame " << i;
    EXPECT_LT(RigidTransform::angularDistance(depthPose, truth) * kRadToDeg, 1.0) << "frame " << i;
    ASSERT_TRUE(r.conditioned.cameraToWorld);
    const RigidTransform colorTruth = truth * depthToColor.inverse();
    EXPECT_LT(RigidTransform::translationDistance(*r.conditioned.cameraToWorld, colorTruth), 0.01)
        << "frame " << i;
    EXPECT_LT(RigidTransform::angularDistance(*r.conditioned.cameraToWorld, colorTruth) * kRadToDeg,
              1.0)
        << "frame " << i;
  }
  ASSERT_NE(pipeline.fusedVolume(), nullptr);
  EXPECT_EQ(pipeline.fusedVolume()->framesIntegrated(), 12u);
}

TEST(MixedRealityPipeline, WithoutTrackingFramesKeepTheirPoses) {
  const RgbdFrame frame = sevenScenes(1)[0];
  MixedRealityPipeline pipeline(test::glContext(), noRendering());
  const FrameResult r = pipeline.process(frame);
  EXPECT_FALSE(r.tracking);
  EXPECT_FALSE(r.cpuMs.trackingMs || r.cpuMs.fusionMs);
  EXPECT_EQ(pipeline.fusedVolume(), nullptr);
  ASSERT_TRUE(r.conditioned.cameraToWorld && frame.colorCameraToWorld());
  EXPECT_LT(RigidTransform::translationDistance(*r.conditioned.cameraToWorld,
                                                *frame.colorCameraToWorld()),
            1e-9);  // metres: the given pose, untouched
}

TEST(MixedRealityPipeline, BadOptionsArePreconditionErrors) {
  using Options = MixedRealityPipelineOptions;
  std::vector<Options> bad(10);
  bad[0].stages.normals = false;  // rendering needs normals
  bad[1].lightEstimationEvery = 0;
  bad[2].conditioning.filter.radius = 0;
  bad[3].render.pcfRadius = 9;
  bad[4].normals.blending.exponent = -1.0f;
  bad[5].estimatedEnvironment = EstimatedEnvironmentOptions{};
  bad[5].estimatedEnvironment->refilterEvery = 0;
  bad[6].estimatedEnvironment = EstimatedEnvironmentOptions{};
  bad[6].estimatedEnvironment->estimator.faceSize = 100;  // not a power of two
  bad[7].tracking = CameraTrackerOptions{};
  bad[7].tracking->maxDepth = 0.05;  // below minDepth
  bad[8].renderScale = 0.0;
  bad[9].renderScale = 1.5;
  for (std::size_t i = 0; i < bad.size(); ++i) {
    EXPECT_THROW(bad[i].validate(), PreconditionError) << i;
    EXPECT_THROW(MixedRealityPipeline(test::glContext(), bad[i]), PreconditionError) << i;
  }
  MixedRealityScene scene;
  scene.estimatedLights = {0};  // the scene has no light 0
  EXPECT_THROW(MixedRealityPipeline(test::glContext(), {}, scene), PreconditionError);
}

}  // namespace
}  // namespace geomr
