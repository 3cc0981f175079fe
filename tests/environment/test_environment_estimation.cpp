// Environment estimation (docs/design.md section 9): tone curve, single image vs LUT, LUT cache,
// stitching against a real panorama, orientation through the estimator and `geomr env`.

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/environment/evaluation.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/single_image.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/ibl.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

constexpr double kPi = 3.14159265358979323846;

cv::Mat bundledPanorama() {
  return readPanorama(test::dataPath("panoramas/st_fagans_interior_512.hdr"));
}

/// A dark panorama with a bright red disk of `radius` radians around direction m.
cv::Mat markerPanorama(int w, const Eigen::Vector3f& m, double radius = 0.08) {
  cv::Mat pano(w / 2, w, CV_32FC3, cv::Scalar(0.05, 0.05, 0.05));
  for (int v = 0; v < pano.rows; ++v)
    for (int u = 0; u < w; ++u)
      if (equirectDirection(u, v, w, w / 2).dot(m) > std::cos(radius))
        pano.at<cv::Vec3f>(v, u) = {4, 0, 0};
  return pano;
}

/// Centroid (pixels) of the red marker in an equirectangular panorama: pixels with red above
/// half the peak and red > 4 blue (the marker is flat-topped, so the first maximum would sit at its
/// edge), only in the hemisphere around `forward` (the single-image methods mirror the marker
/// onto the back). The marker must not straddle the u wrap-around.
cv::Point2d markerCentroid(const cv::Mat& pano,
                           const Eigen::Vector3f& forward = Eigen::Vector3f::Zero()) {
  cv::Mat red;
  cv::extractChannel(pano, red, 0);
  double peak;
  cv::minMaxLoc(red, nullptr, &peak);
  double su = 0, sv = 0, n = 0;
  for (int v = 0; v < pano.rows; ++v)
    for (int u = 0; u < pano.cols; ++u) {
      const cv::Vec3f p = pano.at<cv::Vec3f>(v, u);
      if (p[0] > 0.5 * peak && p[0] > 4 * p[2] &&
          equirectDirection(u, v, pano.cols, pano.rows).dot(forward) >= 0) {
        su += u;
        sv += v;
        n += 1;
      }
    }
  return {su / n, sv / n};
}

/// Yaw and pitch (yawPitchRotation) of a camera whose optical axis is the unit direction d.
void aimAt(const Eigen::Vector3f& d, double& yaw, double& pitch) {
  pitch = std::asin(-d[1]);
  yaw = std::atan2(d[0], d[2]);
}

TEST(SingleImage, RegionsFollowTheGeometry) {
  const cv::Size image(640, 480);
  SingleImageOptions o;
  o.faceSize = 64;
  o.centreFraction = 0.8;
  const LookupTexture lut = LookupTexture::build(image, o);
  // Every texel gets a coordinate inside the image.
  for (const cv::Mat& f : lut.coordinates().faces) {
    double lo, hi;
    cv::minMaxLoc(f.reshape(1), &lo, &hi);
    EXPECT_GE(lo, 0.0);
    EXPECT_LE(hi, 1.0);
  }
  auto st = [&](const Eigen::Vector3f& d) {
    int face, x, y;
    cubeNearestTexel(d, 64, face, x, y);
    return lut.coordinates().faces[face].at<cv::Vec2f>(y, x);
  };
  // The front face is the centre rectangle [1 - f, f]^2, linearly: direction (a, b, 1) -> 0.5 + 0.3
  // (a, b).
  const float a = (10 + 0.5f) / 32 - 1, b = (40 + 0.5f) / 32 - 1;  // a texel centre of +Z
  const cv::Vec2f c = st({a, -b, 1});
  EXPECT_NEAR(c[0], 0.5 + 0.3 * a, 1e-4);
  EXPECT_NEAR(c[1], 0.5 - 0.3 * b, 1e-4);
  // 90 degrees right, level: the right image border, middle row; straight up: the top border.
  EXPECT_NEAR(st({1, 0, 0.01f})[0], 1.0, 0.02);
  EXPECT_NEAR(st({1, 0, 0.01f})[1], 0.5, 0.02);
  EXPECT_NEAR(st({0, -1, 0.01f})[1], 0.0, 0.02);
  // The back is the mirrored front: (x, y, -z) samples where (x, y, z) does.
  for (const Eigen::Vector3f& d : {Eigen::Vector3f(0.3f, 0.2f, 1), Eigen::Vector3f(1, 0.5f, 0.4f),
                                   Eigen::Vector3f(-0.2f, -1, 0.5f)}) {
    const cv::Vec2f f = st(d), k = st({d[0], d[1], -d[2]});
    EXPECT_NEAR(f[0], k[0], 0.02);
    EXPECT_NEAR(f[1], k[1], 0.02);
  }
  // The thesis formula: f = 1 - (480 - 256) / 2 / 480 for 256 px faces.
  SingleImageOptions automatic;
  automatic.faceSize = 256;
  EXPECT_NEAR(automatic.resolveCentreFraction(image), 1.0 - 224.0 / 960.0, 1e-12);
  automatic.faceSize = 512;  // 1.033 by the formula: clamped
  EXPECT_EQ(automatic.resolveCentreFraction(image), kMaxCentreFraction);
}

TEST(SingleImage, LutGivesTheSameCubemap) {
  const cv::Mat color =
      readColorImage(test::dataPath("rgbd/7scenes-redkitchen/frame-000000.color.jpg"));
  const CameraResponse curve = CameraResponse::reinhard(1.0f);
  const cv::Mat hdr = srgb8ToRadiance(color, curve);
  SingleImageOptions o;
  o.faceSize = 256;
  const Cubemap single = estimateSingleImage(hdr, o);
  const Cubemap lut = LookupTexture::build(color.size(), o).apply(hdr);
  double worst = 0;
  for (int f = 0; f < 6; ++f) {
    worst = std::max(worst, cv::norm(radianceToSrgbFloat(single.faces[f], curve),
                                     radianceToSrgbFloat(lut.faces[f], curve), cv::NORM_INF));
  }
  EXPECT_LE(worst, 1.0 / 255.0);
  RecordProperty("max_difference_tone_mapped", std::to_string(worst));
}

TEST(LookupTexture, CachedInAFileKeyedByItsParameters) {
  TempDir dir;
  SingleImageOptions o;
  o.faceSize = 32;
  LutCacheStatus status;
  const LookupTexture a = LookupTexture::loadOrBuild({320, 240}, o, dir / "cache", &status);
  EXPECT_FALSE(status.loaded);
  const fs::path file = fs::path(dir / "cache") / LookupTexture::cacheFileName({320, 240}, o);
  ASSERT_TRUE(fs::exists(file));
  const LookupTexture b = LookupTexture::loadOrBuild({320, 240}, o, dir / "cache", &status);
  EXPECT_TRUE(status.loaded);
  for (int f = 0; f < 6; ++f)
    EXPECT_EQ(cv::norm(a.coordinates().faces[f], b.coordinates().faces[f], cv::NORM_INF), 0.0);
  // Other parameters, other file.
  o.faceSize = 16;
  LookupTexture::loadOrBuild({320, 240}, o, dir / "cache", &status);
  EXPECT_FALSE(status.loaded);
  // A damaged file is rebuilt, not trusted.
  test::copyBytes(file.string(), file.string() + ".part", 100);
  fs::rename(file.string() + ".part", file);
  o.faceSize = 32;
  const LookupTexture c = LookupTexture::loadOrBuild({320, 240}, o, dir / "cache", &status);
  EXPECT_FALSE(status.loaded);
  EXPECT_EQ(c.faceSize(), 32);
  EXPECT_THROW(LookupTexture::load(dir / "missing.geomrlut"), InputError);
}

TEST(Stitching, RotationOnlyReproducesThePanorama) {
  const cv::Mat pano = bundledPanorama();
  const CameraResponse camera = CameraResponse::reinhard(autoExposure(pano));
  const CameraIntrinsics k = CameraIntrinsics::fromHorizontalFov(160, 120, 60.0 * kPi / 180.0);
  StitchingOptions so;
  so.faceSize = 128;
  Stitcher stitcher(so);
  for (const RigidTransform& pose : makeCameraPath(CameraPath::Rotation, 40)) {
    stitcher.add(srgb8ToRadiance(renderCameraView(pano, k, pose, camera), camera), k, pose);
  }
  cv::Mat truth;
  cv::resize(pano, truth, cv::Size(256, 128), 0, 0, cv::INTER_AREA);
  const cv::Mat estimate = cubemapToEquirect(stitcher.radiance(), 256);
  cv::Mat coverage;
  cv::extractChannel(cubemapToEquirect(stitcher.coverage(), 256), coverage, 0);
  const PanoramaComparison c = comparePanoramas(estimate, truth, coverage, camera);
  EXPECT_GT(c.coverage, 0.85);
  EXPECT_GT(c.psnr, 30.0);
  EXPECT_GT(c.ssim, 0.85);
  RecordProperty("psnr_db", std::to_string(c.psnr));
  RecordProperty("ssim", std::to_string(c.ssim));
  RecordProperty("coverage", std::to_string(c.coverage));
}

TEST(Stitching, AlphaFollowsTheBias) {
  // One frame looking along +Z: the image centre is fully written (A = min(1, 1.4) clamped to 1),
  // a texel at R = V.V = 0.5 gets A = 0.5 * 1.4 = 0.7, the image corners nothing.
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(64, 64, 32, 32, 31.5, 31.5);  // 90 degrees
  StitchingOptions so;
  so.faceSize = 64;
  so.prefilterImage = false;
  Stitcher s(so);
  s.add(cv::Mat(64, 64, CV_32FC3, cv::Scalar::all(2.0)), k, RigidTransform::identity());
  EXPECT_NEAR(s.coverage().faces[kPosZ].at<float>(32, 32), 1.0f, 1e-6);
  // Texel centre x = 32 + 22.5 (s = 0.8594) on +Z: V.x = 2 s - 1 = 0.71875 -> R = 0.5166.
  const float vx = 2.0f * (32 + 22 + 0.5f) / 64 - 1;
  EXPECT_NEAR(s.coverage().faces[kPosZ].at<float>(32, 54),
              (1 - vx * vx - std::pow(2 * 32.5f / 64 - 1, 2)) * 1.4f, 1e-4);
  EXPECT_EQ(s.coverage().faces[kPosZ].at<float>(0, 0), 0.0f);
  EXPECT_EQ(s.coverage().faces[kNegZ].at<float>(32, 32), 0.0f);
  EXPECT_NEAR(s.radiance().faces[kPosZ].at<cv::Vec3f>(32, 54)[0], 2.0f, 1e-5);
}

TEST(Orientation, MarkerThroughEveryMethodLandsAtItsDirection) {
  const int w = 256;
  const Eigen::Vector3f m = equirectDirection(80, 40, w, w / 2);  // left of forward, above horizon
  const cv::Mat pano = markerPanorama(w, m);
  const CameraResponse curve = CameraResponse::reinhard(1.0f);
  const CameraIntrinsics k = CameraIntrinsics::fromHorizontalFov(160, 120, 60.0 * kPi / 180.0);
  double yaw, pitch;
  aimAt(m, yaw, pitch);
  // Aim off the marker so that a mirrored image or a wrong rotation would put it elsewhere.
  const RigidTransform pose(yawPitchRotation(yaw + 0.15, pitch - 0.1), Eigen::Vector3d::Zero());
  const cv::Mat image = renderCameraView(pano, k, pose, curve);

  // Where each method must put the marker. Stitching is geometric: at m. The single-image mapping
  // is not: the centre rectangle [1 - f, f]^2 of the image spans the whole front face, so image
  // point (xn, yn) lands at camera-frame direction ((xn - 0.5), (yn - 0.5), f - 0.5), rotated by
  // the pose.
  const Eigen::Vector3d mc = pose.rotation().transpose() * m.cast<double>();
  const double xn = (k.fx * mc[0] / mc[2] + k.cx + 0.5) / k.width;
  const double yn = (k.fy * mc[1] / mc[2] + k.cy + 0.5) / k.height;
  SingleImageOptions so;
  so.faceSize = 64;
  const double f = so.resolveCentreFraction({k.width, k.height});
  const Eigen::Vector3d sc = pose.rotation() * Eigen::Vector3d(xn - 0.5, yn - 0.5, f - 0.5);
  const Eigen::Vector3f singleAt = sc.cast<float>().normalized();
  ASSERT_GT(std::acos(singleAt.dot(m)), 0.1);  // the two predictions differ

  for (EnvironmentMethod method : {EnvironmentMethod::SingleImage, EnvironmentMethod::Lut,
                                   EnvironmentMethod::Stitch, EnvironmentMethod::StitchLut}) {
    EnvironmentOptions o;
    o.method = method;
    o.faceSize = 64;
    o.camera = curve;  // the response the frame was taken with: the marker's radiance comes back
    EnvironmentEstimator est(o);
    est.add(image, k, pose);
    const Cubemap env = est.environment();
    const bool geometric =
        method == EnvironmentMethod::Stitch || method == EnvironmentMethod::StitchLut;
    const Eigen::Vector3f expected = geometric ? m : singleAt;
    // The marker is at its expected direction ...
    EXPECT_GT(sampleCubemap(env, expected)[0], 2.0f) << toString(method);
    // ... and the red blob of the panorama is centred there (stitch+lut also shows the LUT's
    // copy where stitching has not looked).
    if (method == EnvironmentMethod::StitchLut) continue;
    const Eigen::Vector3f forward = pose.rotation().col(2).cast<float>();
    const cv::Point2d peak = markerCentroid(cubemapToEquirect(env, w), forward);
    double u, v;
    equirectCoords(expected, w, w / 2, u, v);
    EXPECT_LE(std::abs(peak.x - u), 1.5) << toString(method);
    EXPECT_LE(std::abs(peak.y - v), 1.5) << toString(method);
  }
}

TEST(StitchLut, FillsWhatTheCameraHasNotSeen) {
  const cv::Mat pano = bundledPanorama();
  const CameraResponse camera = CameraResponse::reinhard(autoExposure(pano));
  const CameraIntrinsics k = CameraIntrinsics::fromHorizontalFov(160, 120, 60.0 * kPi / 180.0);
  EnvironmentOptions o;
  o.method = EnvironmentMethod::StitchLut;
  o.faceSize = 32;
  o.camera = camera;
  EnvironmentEstimator est(o);
  for (const RigidTransform& pose : makeCameraPath(CameraPath::HandHeld, 8)) {
    est.add(renderCameraView(pano, k, pose, camera), k, pose);
  }
  const Cubemap cov = est.coverage();
  const Cubemap env = est.environment();
  EXPECT_LT(cov.faces[kNegY].at<float>(16, 16), 0.01f);     // the ceiling was never seen
  EXPECT_GT(cv::norm(env.faces[kNegY], cv::NORM_L1), 0.0);  // but it has light from the LUT
  double lo;
  for (const cv::Mat& f : env.faces) {
    cv::minMaxLoc(f.reshape(1), &lo);
    EXPECT_GE(lo, 0.0);
  }
  EXPECT_THROW(est.add(renderCameraView(pano, k, RigidTransform(), camera), k, std::nullopt),
               InputError);
}

/// stitch+nn (docs/design.md section 9.4) against stitch on one rotation-only path: a ring of yaws
/// at the horizon, pitch +-0.15 rad, so the ceiling and the floor stay unseen.
class StitchNnTest : public ::testing::Test {
 protected:
  static EnvironmentOptions options(EnvironmentMethod method, int nnEvery = 1) {
    EnvironmentOptions o;
    o.method = method;
    o.faceSize = 32;
    o.camera = CameraResponse::reinhard(autoExposure(pano()));
    o.inpaintModel = test::dataPath("models/inpainting.onnx");
    o.nnEvery = nnEvery;
    return o;
  }
  static const cv::Mat& pano() {
    static const cv::Mat p = bundledPanorama();
    return p;
  }
  static void addFrames(EnvironmentEstimator& est, int first, int last) {
    const CameraIntrinsics k = CameraIntrinsics::fromHorizontalFov(160, 120, 60.0 * kPi / 180.0);
    const CameraResponse camera = CameraResponse::reinhard(autoExposure(pano()));
    for (int i = first; i < last; ++i) {
      const RigidTransform pose(yawPitchRotation(2 * kPi * i / 12, i % 2 ? 0.15 : -0.15),
                                Eigen::Vector3d::Zero());
      est.add(renderCameraView(pano(), k, pose, camera), k, pose);
    }
  }
};

TEST_F(StitchNnTest, EqualsStitchWhereSeenAndFillsTheRest) {
  EnvironmentEstimator stitch(options(EnvironmentMethod::Stitch));
  EnvironmentEstimator nn(options(EnvironmentMethod::StitchNn));
  addFrames(stitch, 0, 12);
  addFrames(nn, 0, 12);
  const Cubemap cov = nn.coverage(), a = stitch.environment(), b = nn.environment();
  ASSERT_EQ(b.size(), 32);
  ASSERT_EQ(b.type(), CV_32FC3);
  int full = 0, unseen = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x) {
        const float alpha = cov.faces[f].at<float>(y, x);
        const cv::Vec3f s = a.faces[f].at<cv::Vec3f>(y, x), n = b.faces[f].at<cv::Vec3f>(y, x);
        for (int c = 0; c < 3; ++c) {
          ASSERT_TRUE(std::isfinite(n[c])) << f << " " << y << " " << x;
          ASSERT_GE(n[c], 0.0f) << f << " " << y << " " << x;
        }
        if (alpha >= 1.0f) {
          ++full;
          EXPECT_LE(cv::norm(n - s, cv::NORM_INF), 1e-4) << f << " " << y << " " << x;
        } else if (alpha == 0.0f) {
          ++unseen;
          EXPECT_GT(n[0] + n[1] + n[2], 0.0f) << "unfilled texel " << f << " " << y << " " << x;
        }
      }
  EXPECT_GT(full, 6 * 32 * 32 / 10);  // both cases are exercised
  EXPECT_GT(unseen, 6 * 32 * 32 / 10);
  EXPECT_LT(cov.faces[kNegY].at<float>(16, 16), 0.01f);   // the ceiling was never seen ...
  EXPECT_EQ(cv::norm(a.faces[kNegY], cv::NORM_L1), 0.0);  // stitch leaves it black ...
  EXPECT_GT(cv::norm(b.faces[kNegY], cv::NORM_L1), 0.0);  // stitch+nn fills it
  EXPECT_THROW(nn.add(cv::Mat(120, 160, CV_8UC3, cv::Scalar::all(0)),
                      CameraIntrinsics::fromHorizontalFov(160, 120, 1.0), std::nullopt),
               InputError);
}

TEST_F(StitchNnTest, NnEveryReusesTheLastCompletion) {
  EnvironmentEstimator every(options(EnvironmentMethod::StitchNn, 1));
  EnvironmentEstimator seldom(options(EnvironmentMethod::StitchNn, 100));
  addFrames(every, 0, 3);
  addFrames(seldom, 0, 3);
  const Cubemap first = seldom.environment();  // the first call always runs the network
  EXPECT_LE(cv::norm(first.faces[kNegY], every.environment().faces[kNegY], cv::NORM_INF), 1e-5);
  addFrames(every, 3, 12);
  addFrames(seldom, 3, 12);
  // The ceiling stays unseen, so there the result is the completion itself: reused by `seldom`,
  // recomputed from more of the room by `every`.
  EXPECT_EQ(cv::norm(seldom.environment().faces[kNegY], first.faces[kNegY], cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(every.environment().faces[kNegY], first.faces[kNegY], cv::NORM_INF), 0.0);
}

TEST(StitchNn, MethodNameAndModelErrors) {
  EXPECT_EQ(parseEnvironmentMethod("stitch+nn"), EnvironmentMethod::StitchNn);
  EXPECT_STREQ(toString(EnvironmentMethod::StitchNn), "stitch+nn");
  EnvironmentOptions o;
  o.method = EnvironmentMethod::StitchNn;
  o.faceSize = 16;
  o.inpaintModel = "/nonexistent/inpainting.onnx";
  try {
    EnvironmentEstimator est(o);
    FAIL() << "a missing model must not load";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/inpainting.onnx"), std::string::npos)
        << e.what();
  }
  o.inpaintModel.clear();
  EXPECT_THROW(EnvironmentEstimator{o}, InputError);
  o.inpaintModel = test::dataPath("models/inpainting.onnx");
  o.nnEvery = 0;
  EXPECT_THROW(EnvironmentEstimator{o}, PreconditionError);
  // The other methods never load a model.
  o.method = EnvironmentMethod::Stitch;
  o.nnEvery = 1;
  o.inpaintModel = "/nonexistent/inpainting.onnx";
  EXPECT_NO_THROW(EnvironmentEstimator{o});
}

TEST(GeomrEnv, WritesPanoramaExrInTheSpecOrientation) {
  // A colour-only sequence with poses (7-Scenes layout) looking at a marker.
  TempDir dir;
  const int w = 256;
  const Eigen::Vector3f m = equirectDirection(170, 50, w, w / 2);  // right of forward, slightly up
  const cv::Mat pano = markerPanorama(w, m);
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(160, 120, 140, 140, 79.5, 59.5);
  const fs::path seq = dir.path() / "seq";
  fs::create_directories(seq);
  test::writeText((seq / "camera-intrinsics.txt").string(), "140 0 79.5\n0 140 59.5\n0 0 1\n");
  double yaw, pitch;
  aimAt(m, yaw, pitch);
  for (int i = 0; i < 3; ++i) {
    const RigidTransform pose(yawPitchRotation(yaw + 0.1 * (i - 1), pitch + 0.05 * i),
                              Eigen::Vector3d(0, 0, 0));
    writeImageAtomic((seq / test::frameName(i, "color.png")).string(),
                     renderCameraView(pano, k, pose, CameraResponse{}));
    std::ofstream(seq / test::frameName(i, "pose.txt")) << pose.matrix() << "\n";
  }
  const fs::path out = dir.path() / "out";
  const test::CliResult r =
      test::runCli({"env", seq.string(), "--method", "stitch", "--size", "64", "--out",
                    out.string(), "--quiet", "--lut-cache", (dir / "cache")});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  for (const char* name : {"panorama.exr", "panorama.png", "coverage.png", "stats.json"}) {
    EXPECT_TRUE(fs::exists(out / name)) << name;
  }
  const cv::Mat exr = readPanorama((out / "panorama.exr").string());
  ASSERT_EQ(exr.size(), cv::Size(128, 64));
  // Channel 0 is the file's R (readPanorama converts from OpenCV's BGR).
  const cv::Point2d peak = markerCentroid(exr);
  double u, v;
  equirectCoords(m, 128, 64, u, v);
  EXPECT_LE(std::abs(peak.x - u), 1.0);
  EXPECT_LE(std::abs(peak.y - v), 1.0);
  const cv::Vec3f atMarker = exr.at<cv::Vec3f>(cvRound(peak.y), cvRound(peak.x));
  EXPECT_GT(atMarker[0], 5 * atMarker[2]);  // red in R, not swapped into B
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

TEST(GeomrIbl, DfgFileHoldsTheTableInRgbOrder) {
  TempDir dir;
  const test::CliResult r = test::runCli(
      {"ibl", "dfg", "--size", "16", "--samples", "64", "--out", dir / "dfg.exr", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  const cv::Mat file = cv::imread(dir / "dfg.exr", cv::IMREAD_UNCHANGED);  // BGR as stored
  ASSERT_EQ(file.size(), cv::Size(16, 16));
  ASSERT_EQ(file.type(), CV_32FC3);
  const cv::Mat dfg = computeDfg(16, 64);
  for (int j = 0; j < 16; j += 5)
    for (int i = 0; i < 16; i += 5) {
      const cv::Vec3f f = file.at<cv::Vec3f>(j, i), t = dfg.at<cv::Vec3f>(j, i);
      EXPECT_NEAR(f[2], t[0], 1e-6);  // file R = A
      EXPECT_NEAR(f[1], t[1], 1e-6);  // file G = B
      EXPECT_NEAR(f[0], t[2], 1e-6);  // file B = diffuse
    }
  EXPECT_NE(test::runCli({"ibl", "dfg", "--out", dir / "dfg.png"}).exitCode, 0);
}

TEST(GeomrIbl, PrefilterWritesEveryMipAsFaces) {
  TempDir dir;
  const test::CliResult r = test::runCli(
      {"ibl", "prefilter", test::dataPath("panoramas/st_fagans_interior_512.hdr"), "--out",
       dir / "probe", "--size", "32", "--levels", "3", "--irradiance-size", "8", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  for (const char* face : {"px", "nx", "py", "ny", "pz", "nz"}) {
    for (int mip = 0; mip < 3; ++mip) {
      const fs::path p =
          dir.path() / "probe" / ("specular_m" + std::to_string(mip) + "_" + face + ".exr");
      ASSERT_TRUE(fs::exists(p)) << p;
    }
    EXPECT_TRUE(fs::exists(dir.path() / "probe" / (std::string("irradiance_") + face + ".exr")));
  }
  const cv::Mat m2 =
      cv::imread((dir.path() / "probe" / "specular_m2_pz.exr").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(m2.size(), cv::Size(8, 8));
  EXPECT_TRUE(fs::exists(dir.path() / "probe" / "probe.json"));
  EXPECT_NE(test::runCli({"ibl", "prefilter", dir / "missing.hdr", "--out", dir / "x"}).exitCode,
            0);
}

TEST(GeomrEnv, SnapshotsAndErrors) {
  TempDir dir;
  test::copySevenScenes(dir / "seq", 4);
  const test::CliResult r =
      test::runCli({"env", dir / "seq", "--method", "stitch+lut", "--size", "16", "--every", "2",
                    "--out", dir / "out", "--lut-cache", dir / "cache", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "snapshots" / "panorama_000001.png"));
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "snapshots" / "coverage_000003.png"));
  EXPECT_EQ(cv::imread(dir / "out/coverage.png", cv::IMREAD_UNCHANGED).size(), cv::Size(32, 16));
  const test::CliResult bad =
      test::runCli({"env", dir / "seq", "--method", "nn", "--out", dir / "o2"});
  EXPECT_EQ(bad.exitCode, 2);  // a usage error: not one of the methods
  EXPECT_NE(bad.err.find("stitch+lut"), std::string::npos) << bad.err;
}

TEST(GeomrEnv, StitchNnWithTheBundledModelAndAMissingOne) {
  TempDir dir;
  test::copySevenScenes(dir / "seq", 3);
  const test::CliResult r = test::runCli({"env", dir / "seq", "--method", "stitch+nn", "--size",
                                          "16", "--every", "2", "--out", dir / "out", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  const cv::Mat exr = readPanorama((dir.path() / "out" / "panorama.exr").string());
  ASSERT_EQ(exr.size(), cv::Size(32, 16));
  EXPECT_TRUE(cv::checkRange(exr, true, nullptr, 0.0, 1e30));
  EXPECT_TRUE(fs::exists(dir.path() / "out" / "snapshots" / "panorama_000001.png"));
  std::ifstream in(dir / "out/stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  EXPECT_EQ(stats["method"], "stitch+nn");
  EXPECT_NE(stats["inpaint_model"].get<std::string>().find("inpainting.onnx"), std::string::npos);

  const test::CliResult noModel =
      test::runCli({"env", dir / "seq", "--method", "stitch+nn", "--size", "16", "--model",
                    dir / "none.onnx", "--out", dir / "o2", "--quiet"});
  EXPECT_EQ(noModel.exitCode, 1);
  EXPECT_NE(noModel.err.find("none.onnx"), std::string::npos) << noModel.err;
  EXPECT_NE(test::runCli({"env", "--help"}).out.find("stitch+nn"), std::string::npos);
}

}  // namespace
}  // namespace geomr

namespace geomr {
namespace {

TEST(GeomrEnvEval, ReportsEveryMethodAndPath) {
  TempDir dir;
  const test::CliResult r = test::runCli(
      {"env-eval", test::dataPath("panoramas/st_fagans_interior_512.hdr"), "--out", dir / "eval",
       "--size", "16", "--frames", "12", "--width", "64", "--height", "48", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / "eval/report.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["results"].size(), 3u);
  for (const auto& e : j["results"]) {
    for (const char* m : {"stitch", "stitch+lut", "lut", "single"}) {
      const auto& v = e["methods"][m];
      EXPECT_GT(v["psnr"].get<double>(), 5.0) << e["path"] << " " << m;
      EXPECT_LE(v["ssim"].get<double>(), 1.0);
      EXPECT_GE(v["coverage"].get<double>(), 0.0);
    }
    EXPECT_TRUE(fs::exists(dir.path() / "eval" / e["picture"].get<std::string>()));
  }
  // The hand-held path never sees the ceiling: stitching covers less than the rotation path.
  EXPECT_LT(j["mean"]["handheld"]["stitch"]["coverage"].get<double>(),
            j["mean"]["rotation"]["stitch"]["coverage"].get<double>());
  EXPECT_TRUE(fs::exists(dir.path() / "eval" / "index.html"));
  EXPECT_EQ(j["camera_response"], "srgb");  // the default: a standard camera
  EXPECT_EQ(j["estimator_response"], "srgb");
}

/// Stitching a standard camera's frames (linear x exposure, clipped at 1, sRGB) reproduces what
/// the camera recorded far better when the estimator linearises them with the same response
/// than with Reinhard's inverse (the wave-1 environment curve).
TEST(GeomrEnvEval, TheMatchingCameraResponseStitchesBetter) {
  TempDir dir;
  auto stitchPsnr = [&](const std::string& response) {
    const fs::path out = dir / ("eval_" + response);
    const test::CliResult r =
        test::runCli({"env-eval", test::dataPath("panoramas/st_fagans_interior_512.hdr"), "--out",
                      out, "--size", "32", "--frames", "24", "--width", "96", "--height", "72",
                      "--camera", "srgb", "--response", response, "--quiet"});
    EXPECT_EQ(r.exitCode, 0) << r.err;
    std::ifstream in(out / "report.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j["estimator_response"], response);
    return j["mean"]["rotation"]["stitch"]["psnr_camera"].get<double>();
  };
  const double matched = stitchPsnr("srgb"), mismatched = stitchPsnr("reinhard");
  EXPECT_GT(matched, mismatched + 3.0) << matched << " vs " << mismatched << " dB";
  EXPECT_GT(matched, 25.0);
}

}  // namespace
}  // namespace geomr
