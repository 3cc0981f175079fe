// The camera response (lighting/camera_response.hpp): each curve against its formula, the
// inverse against the forward, and the renderer's round trip of untouched real pixels for every
// response and exposure (docs/design.md section 7, "Camera response").

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/renderer.hpp"
#include "render_test_support.hpp"

namespace geomr {
namespace {

using Curve = CameraResponse::Curve;

TEST(CameraResponse, SrgbIsLinearTimesExposureClippedAtOne) {
  const CameraResponse r{Curve::Srgb, 2.0f};
  EXPECT_FLOAT_EQ(r.toDisplay(0.1f), 0.2f);
  EXPECT_FLOAT_EQ(r.toDisplay(0.7f), 1.0f);  // 1.4 clips
  EXPECT_FLOAT_EQ(r.toDisplay(-1.0f), 0.0f);
  EXPECT_FLOAT_EQ(r.toRadiance(0.5f), 0.25f);
  EXPECT_FLOAT_EQ(r.toRadiance(1.0f), 0.5f);  // a saturated pixel: 1 / e, no expansion
  // sRGB 128 decodes to ((128/255 + 0.055) / 1.055)^2.4 = 0.2158605 (IEC 61966-2-1).
  const cv::Vec3f px = r.pixelRadiance(cv::Vec3b(128, 0, 255));
  EXPECT_NEAR(px[0], 0.2158605f / 2.0f, 1e-6f);
  EXPECT_NEAR(px[1], 0.0f, 1e-7f);
  EXPECT_NEAR(px[2], 0.5f, 1e-6f);
}

TEST(CameraResponse, KneeIsLinearBelowTheKneeAndExpandsSaturatedPixels) {
  const CameraResponse r{Curve::SrgbKnee, 2.0f, 8.0f, 0.6f};
  EXPECT_NEAR(r.toDisplay(0.15f), 0.3f, 1e-7f);  // e L = 0.3 < k
  EXPECT_LT(r.toDisplay(1.0f), 1.0f);            // e L = 2: 0.6 + 0.4 (1 - exp(-3.5)) = 0.988
  EXPECT_GT(r.toDisplay(1.5f), r.toDisplay(1.45f));
  // The shoulder is C1 at the knee: slope 1 on both sides.
  const float h = 1e-3f;
  EXPECT_NEAR((r.toDisplay((0.6f + h) / 2.0f) - r.toDisplay(0.6f / 2.0f)) / h, 1.0f, 2e-3f);
  // White is clamped to 1 - 0.5/255 before inversion: y = 0.998039, so the radiance is
  // (0.6 - 0.4 ln(1 - (y - 0.6) / 0.4)) / e = (0.6 + 0.4 ln(0.4 / 0.001961)) / 2 = 2.7276 / 2.
  EXPECT_NEAR(r.toRadiance(1.0f), 2.7276f / 2.0f, 1e-3f);
}

TEST(CameraResponse, ReinhardMapsWhiteToOneAndSaturatedPixelsToWhite) {
  const CameraResponse r = CameraResponse::reinhard(1.0f, 8.0f);
  EXPECT_NEAR(r.toDisplay(8.0f), 1.0f, 1e-6f);
  EXPECT_NEAR(r.toDisplay(100.0f), 1.0f, 1e-6f);  // clamped at W
  EXPECT_NEAR(r.toRadiance(1.0f), 8.0f, 1e-5f);
  // c = x (1 + 1/W) / (1 + x) at x = 1: 2 x 1.125 / 2 / ... = 0.5625.
  EXPECT_NEAR(r.toDisplay(1.0f), 0.5625f, 1e-6f);
  const CameraResponse e = CameraResponse::reinhard(4.0f, 8.0f);
  EXPECT_NEAR(e.toRadiance(e.toDisplay(0.7f)), 0.7f, 1e-5f);
}

TEST(CameraResponse, EveryCurveInvertsItsForward) {
  for (const Curve c : {Curve::Srgb, Curve::SrgbKnee, Curve::Reinhard}) {
    for (const float e : {0.25f, 1.0f, 3.0f}) {
      const CameraResponse r{c, e};
      for (float y = 0.0f; y < 0.99f; y += 0.01f) {
        EXPECT_NEAR(r.toDisplay(r.toRadiance(y)), y, 1e-5f) << toString(c) << " e " << e;
      }
      // An 8-bit picture survives the way to radiance and back unchanged.
      cv::Mat ramp(1, 256, CV_8UC3);
      for (int i = 0; i < 256; ++i) ramp.at<cv::Vec3b>(0, i) = cv::Vec3b(i, 255 - i, i / 2);
      EXPECT_EQ(cv::norm(radianceToSrgb8(srgb8ToRadiance(ramp, r), r), ramp, cv::NORM_INF), 0.0)
          << toString(c) << " e " << e;
    }
  }
}

TEST(CameraResponse, NamesRoundTripAndBadValuesAreRejected) {
  for (const Curve c : {Curve::Srgb, Curve::SrgbKnee, Curve::Reinhard}) {
    EXPECT_EQ(parseResponseCurve(toString(c)), c);
  }
  EXPECT_FALSE(parseResponseCurve("linear").has_value());
  EXPECT_THROW((CameraResponse{Curve::Srgb, 0.0f}.validate()), PreconditionError);
  EXPECT_THROW((CameraResponse{Curve::Reinhard, 1.0f, NAN}.validate()), PreconditionError);
  EXPECT_THROW((CameraResponse{Curve::SrgbKnee, 1.0f, 8.0f, 1.0f}.validate()), PreconditionError);
  EXPECT_THROW(srgb8ToRadiance(cv::Mat(2, 2, CV_8UC3), CameraResponse{Curve::Srgb, -1.0f}),
               PreconditionError);
}

/// With no virtual object, every real pixel (with and without depth) must come out as the
/// camera's pixel, for every response, camera exposure and display exposure (fixed or
/// automatic): the renderer divides the camera radiance by the display exposure and the display
/// side applies the forward of the same response.
TEST(CameraResponse, UntouchedRealPixelsKeepTheCameraValueUnderEveryResponse) {
  const CameraIntrinsics k = test::smallCamera();
  cv::Mat color(k.height, k.width, CV_8UC3);
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u)
      color.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<std::uint8_t>(u * 255 / (k.width - 1)),
                                            static_cast<std::uint8_t>(v * 255 / (k.height - 1)),
                                            static_cast<std::uint8_t>((u * 7 + v * 3) % 256));
  auto wall = test::planeFrame(k, {0, 0, -1}, -2.0);
  wall.depth(cv::Rect(0, 0, 80, 120)).setTo(0.0f);  // half without depth: background
  RenderScene scene;
  Light sun;
  sun.direction = {0.0f, 1.0f, 1.0f};
  scene.lights = {sun};
  for (const Curve c : {Curve::Srgb, Curve::SrgbKnee, Curve::Reinhard}) {
    for (const bool automatic : {false, true}) {
      RenderOptions o;
      o.camera = CameraResponse{c, 0.5f};
      o.exposure.automatic = automatic;
      o.exposure.fixedExposure = 2.0f;
      Renderer renderer(test::glContext(), k, o);
      for (int frame = 0; frame < 2; ++frame) {
        const RenderOutput out =
            renderer.render(scene, {color, wall.depth, wall.normals, {}, {}}, false);
        cv::Mat diff;
        cv::absdiff(out.image, color, diff);
        double worst = 0.0;
        cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
        EXPECT_LE(worst, 1.0) << toString(c) << (automatic ? " auto" : " fixed");  // 8-bit only
      }
    }
  }
}

}  // namespace
}  // namespace geomr
