// The GL path of the environment methods (docs/design.md section 9.2, 9.3) against the CPU
// reference, headless on Mesa llvmpipe through EGL: LUT (RG32F and RG16F) against the single-image
// method, layered rendering into every face, GL stitching against Stitcher, the shared far-plane
// geometry, bad input.

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/environment/evaluation.hpp"
#include "geomr/environment/gl_environment.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/single_image.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "render_test_support.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Per-channel differences of two radiance cube maps after the environment tone mapping
/// (radianceToSrgbFloat: sRGB-encoded display values in [0, 1]), in units of 1/255.
struct ToneMappedDifference {
  double max = 0.0;          ///< largest |a - b| over texels and channels, 1/255
  double mean = 0.0;         ///< mean |a - b|, 1/255
  double shareAbove1 = 0.0;  ///< share of the channels with |a - b| > 1/255
};

ToneMappedDifference toneMappedDifference(const Cubemap& a, const Cubemap& b,
                                          const CameraResponse& curve) {
  ToneMappedDifference d;
  double sum = 0.0, above = 0.0, count = 0.0;
  for (int f = 0; f < 6; ++f) {
    cv::Mat diff;
    cv::absdiff(radianceToSrgbFloat(a.faces[f], curve), radianceToSrgbFloat(b.faces[f], curve),
                diff);
    diff = diff.reshape(1) * 255.0;
    double hi;
    cv::minMaxLoc(diff, nullptr, &hi);
    d.max = std::max(d.max, hi);
    sum += cv::sum(diff)[0];
    above += cv::countNonZero(diff > 1.0);
    count += static_cast<double>(diff.total());
  }
  d.mean = sum / count;
  d.shareAbove1 = above / count;
  return d;
}

double maxAbsDifference(const Cubemap& a, const Cubemap& b) {
  double worst = 0.0;
  for (int f = 0; f < 6; ++f)
    worst = std::max(worst, cv::norm(a.faces[f], b.faces[f], cv::NORM_INF));
  return worst;
}

const cv::Mat& kitchenHdr() {
  static const cv::Mat hdr = srgb8ToRadiance(
      readColorImage(test::dataPath("rgbd/7scenes-redkitchen/frame-000000.color.jpg")));
  return hdr;
}

SingleImageOptions faces(int n) {
  SingleImageOptions o;
  o.faceSize = n;
  return o;
}

TEST(GlLookupTexture, Rg32fEqualsTheCpuSingleImageMethod) {
  const Cubemap single = estimateSingleImage(kitchenHdr(), faces(128));
  GlLookupTexture lut(test::glContext(), LookupTexture::build(kitchenHdr().size(), faces(128)),
                      LutFormat::Rg32f);
  const ToneMappedDifference d = toneMappedDifference(single, lut.apply(kitchenHdr()), {});
  EXPECT_LE(d.max, 1.0);  // within 1/255 after tone mapping everywhere
  std::cout << "GL LUT RG32F vs CPU single image (128 px faces, 640 x 480): max " << d.max
            << "/255, mean " << d.mean << "/255, share > 1/255 " << d.shareAbove1 << "\n";
  RecordProperty("max_per_255", std::to_string(d.max));
  RecordProperty("mean_per_255", std::to_string(d.mean));
}

TEST(GlLookupTexture, Rg16fWithinTheMeasuredBound) {
  // Half floats hold s, t in [0.5, 1) with a step of 2^-11: 0.31 px at 640 px (up to 0.16 px
  // rounding). That is invisible on smooth regions and up to tens of 1/255 at sharp edges; the
  // mean stays under 1/255 (docs/benchmarks.md gives the measured numbers).
  const Cubemap single = estimateSingleImage(kitchenHdr(), faces(128));
  GlLookupTexture lut(test::glContext(), LookupTexture::build(kitchenHdr().size(), faces(128)),
                      LutFormat::Rg16f);
  EXPECT_EQ(lut.format(), LutFormat::Rg16f);
  const ToneMappedDifference d = toneMappedDifference(single, lut.apply(kitchenHdr()), {});
  // Measured on llvmpipe: mean 0.37/255, 8.1 % of the channels above 1/255, largest 21.9/255.
  EXPECT_LE(d.mean, 0.5);          // 1/255, mean over all channels
  EXPECT_LE(d.shareAbove1, 0.12);  // share of channels that move by more than 1/255
  EXPECT_GT(d.max, 0.0);           // it is really half precision
  std::cout << "GL LUT RG16F vs CPU single image (128 px faces, 640 x 480): max " << d.max
            << "/255, mean " << d.mean << "/255, share > 1/255 " << d.shareAbove1 << "\n";
  RecordProperty("max_per_255", std::to_string(d.max));
  RecordProperty("mean_per_255", std::to_string(d.mean));
  RecordProperty("share_above_1_255", std::to_string(d.shareAbove1));
}

TEST(GlLookupTexture, LayeredRenderingWritesEveryFace) {
  // A constant image reaches every texel of every face (the LUT maps all of them).
  const cv::Mat image(48, 64, CV_32FC3, cv::Scalar(0.25, 0.5, 2.0));
  GlLookupTexture lut(test::glContext(), LookupTexture::build(image.size(), faces(32)));
  const Cubemap out = lut.apply(image);
  ASSERT_EQ(out.size(), 32);
  for (int f = 0; f < 6; ++f) {
    const Cubemap expected = Cubemap::create(32, CV_32FC3, cv::Scalar(0.25, 0.5, 2.0));
    EXPECT_LE(cv::norm(out.faces[f], expected.faces[f], cv::NORM_INF), 1e-6) << "face " << f;
  }
  // A second frame replaces the first.
  lut.render(cv::Mat(48, 64, CV_32FC3, cv::Scalar::all(1.0)));
  Cubemap again;
  lut.readBack(again);
  for (int f = 0; f < 6; ++f) EXPECT_NEAR(cv::mean(again.faces[f])[2], 1.0, 1e-6);
  EXPECT_GE(lut.lastTiming().wallMs, 0.0);
}

TEST(GlLookupTexture, BadInputIsAPreconditionError) {
  GlLookupTexture lut(test::glContext(), LookupTexture::build({64, 48}, faces(16)));
  EXPECT_THROW(lut.render(cv::Mat(48, 63, CV_32FC3, cv::Scalar::all(1))), PreconditionError);
  EXPECT_THROW(lut.render(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(1))), PreconditionError);
  EXPECT_THROW(lut.render(cv::Mat()), PreconditionError);
}

TEST(StitchingGeometry, FarPlaneCornersFromTheFrustumPlanes) {
  // The Gribb-Hartmann corners lie on the far plane forward . (P - c) = far and project to the
  // image's corner pixel edges.
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(160, 120, 150, 140, 82, 57);
  const RigidTransform pose(yawPitchRotation(0.7, -0.3), Eigen::Vector3d(0.3, -0.2, 0.5));
  StitchingOptions o;
  o.farPlane = 20.0;
  o.probePosition = {0.1, 0.0, -0.2};
  const StitchingGeometry g = stitchingGeometry(k, pose, o);
  const Eigen::Vector3d forward = pose.rotation().col(2);
  const double uv[4][2] = {{-0.5, -0.5}, {159.5, -0.5}, {-0.5, 119.5}, {159.5, 119.5}};
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p(g.corners[i][0] + 0.1, g.corners[i][1], g.corners[i][2] - 0.2);
    EXPECT_NEAR(forward.dot(p - pose.translation()), 20.0, 1e-9);
    const Eigen::Vector3d c = pose.rotation().transpose() * (p - pose.translation());
    EXPECT_NEAR(k.fx * c.x() / c.z() + k.cx, uv[i][0], 1e-9);
    EXPECT_NEAR(k.fy * c.y() / c.z() + k.cy, uv[i][1], 1e-9);
  }
  EXPECT_NEAR(cv::norm(cv::Vec3d(g.farPlane[0], g.farPlane[1], g.farPlane[2])), 1.0, 1e-12);
}

/// Frames of the bundled panorama along a path, as the CPU tests use them.
struct PanoramaFrames {
  CameraIntrinsics k;
  std::vector<RigidTransform> poses;
  std::vector<cv::Mat> images;
};

PanoramaFrames panoramaFrames(CameraPath path, int frames, int width, int height) {
  const cv::Mat pano = readPanorama(test::dataPath("panoramas/st_fagans_interior_512.hdr"));
  const CameraResponse camera = CameraResponse::reinhard(autoExposure(pano));
  PanoramaFrames p{CameraIntrinsics::fromHorizontalFov(width, height, 60.0 * kPi / 180.0),
                   makeCameraPath(path, frames),
                   {}};
  for (const RigidTransform& pose : p.poses) {
    p.images.push_back(srgb8ToRadiance(renderCameraView(pano, p.k, pose, camera), camera));
  }
  return p;
}

/// GL against CPU stitching: largest colour difference relative to the peak radiance, largest
/// coverage difference; and the mean difference of the tone-mapped radiance where coverage >= 0.5
/// (1/255).
void expectGlStitchingMatchesCpu(const PanoramaFrames& frames, bool prefilter,
                                 double colourTolerance, double coverageTolerance,
                                 double meanToneMappedTolerance = 0.1) {
  StitchingOptions o;
  o.faceSize = 64;
  o.prefilterImage = prefilter;
  Stitcher cpu(o);
  GlStitcher gpu(test::glContext(), o);
  for (std::size_t i = 0; i < frames.poses.size(); ++i) {
    cpu.add(frames.images[i], frames.k, frames.poses[i]);
    gpu.add(frames.images[i], frames.k, frames.poses[i]);
  }
  EXPECT_EQ(gpu.frames(), frames.poses.size());
  Cubemap colour, coverage;
  gpu.readBack(colour, coverage);
  const double dc = maxAbsDifference(colour, cpu.premultiplied());
  const double da = maxAbsDifference(coverage, cpu.coverage());
  double peak = 0.0;
  for (const cv::Mat& f : cpu.premultiplied().faces) {
    double hi;
    cv::minMaxLoc(f.reshape(1), nullptr, &hi);
    peak = std::max(peak, hi);
  }
  const CameraResponse curve = CameraResponse::reinhard(1.0f);
  double sum = 0.0, count = 0.0;
  const Cubemap a = stitchedRadiance(colour, coverage), b = cpu.radiance();
  for (int f = 0; f < 6; ++f) {
    cv::Mat diff;
    cv::absdiff(radianceToSrgbFloat(a.faces[f], curve), radianceToSrgbFloat(b.faces[f], curve),
                diff);
    diff.setTo(cv::Scalar::all(0), cpu.coverage().faces[f] < 0.5f);
    const cv::Scalar s3 = cv::sum(diff);
    sum += s3[0] + s3[1] + s3[2];
    count += 3.0 * cv::countNonZero(cpu.coverage().faces[f] >= 0.5f);
  }
  const double meanTone = 255.0 * sum / std::max(count, 1.0);
  std::cout << "GL vs CPU stitching (" << frames.poses.size() << " frames, prefilter " << prefilter
            << "): colour max " << dc << " (peak radiance " << peak << "), coverage max " << da
            << ", tone-mapped mean where seen " << meanTone << "/255\n";
  EXPECT_LE(dc, colourTolerance * peak);
  EXPECT_LE(da, coverageTolerance);
  EXPECT_LE(meanTone, meanToneMappedTolerance);
}

// Without prefiltering both sample the image bilinearly at the same point; measured on llvmpipe:
// colour within 7.3e-6 of the peak radiance, coverage within 1.6e-6.
TEST(GlStitcher, EqualsTheCpuStitcherWithoutPrefilter) {
  expectGlStitchingMatchesCpu(panoramaFrames(CameraPath::Rotation, 6, 80, 60), false, 1e-4, 1e-5);
}

TEST(GlStitcher, EqualsTheCpuStitcherWithTranslation) {
  expectGlStitchingMatchesCpu(panoramaFrames(CameraPath::HandHeld, 6, 80, 60), false, 1e-4, 1e-5);
}

// With prefiltering (pixels 3.4 x finer than the texels) GL's trilinear mipmaps stand in for the
// CPU's area downsampling, so the colour differs by the two filters: measured 0.95/255 mean after
// tone mapping where seen. The CPU also rounds the downsampled image to whole pixels, which moves
// its alpha ellipse by up to 4.2 % in coverage (GL keeps the exact image size).
TEST(GlStitcher, MipmapsStandInForTheCpuAreaPrefilter) {
  expectGlStitchingMatchesCpu(panoramaFrames(CameraPath::Rotation, 6, 160, 120), true, 1.0, 0.06,
                              1.5);
}

TEST(GlStitcher, CoverageIsZeroWhereUnseenAndOneAtTheImageCentre) {
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(64, 64, 32, 32, 31.5, 31.5);  // 90 deg
  StitchingOptions o;
  o.faceSize = 64;
  GlStitcher s(test::glContext(), o);
  s.add(cv::Mat(64, 64, CV_32FC3, cv::Scalar::all(2.0)), k, RigidTransform::identity());
  Cubemap colour, coverage;
  s.readBack(colour, coverage);
  EXPECT_NEAR(coverage.faces[kPosZ].at<float>(32, 32), 1.0f, 1e-6);
  EXPECT_EQ(coverage.faces[kPosZ].at<float>(0, 0), 0.0f);    // outside the inscribed ellipse
  EXPECT_EQ(coverage.faces[kNegZ].at<float>(32, 32), 0.0f);  // behind the camera
  for (int f : {kPosX, kNegX, kPosY, kNegY, kNegZ}) {
    EXPECT_EQ(cv::countNonZero(coverage.faces[f] > 0.0f), 0) << "face " << f;
  }
  // Texel centre x = 54.5 on +Z: V.x = 0.703, V.y = 0.0156 -> A = (1 - R) * 1.4.
  const float vx = 2.0f * (54 + 0.5f) / 64 - 1, vy = 2.0f * 32.5f / 64 - 1;
  EXPECT_NEAR(coverage.faces[kPosZ].at<float>(32, 54), (1 - vx * vx - vy * vy) * 1.4f, 1e-4);
  const Cubemap radiance = stitchedRadiance(colour, coverage);
  EXPECT_NEAR(radiance.faces[kPosZ].at<cv::Vec3f>(32, 54)[0], 2.0f, 1e-5);
  s.reset();
  s.readBack(colour, coverage);
  EXPECT_EQ(cv::countNonZero(coverage.faces[kPosZ] > 0.0f), 0);
  EXPECT_EQ(s.frames(), 0u);
}

TEST(GlStitcher, BadInputIsAPreconditionError) {
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(64, 48, 40, 40, 31.5, 23.5);
  StitchingOptions o;
  o.faceSize = 16;
  GlStitcher s(test::glContext(), o);
  const RigidTransform id = RigidTransform::identity();
  EXPECT_THROW(s.add(cv::Mat(48, 63, CV_32FC3, cv::Scalar::all(1)), k, id), PreconditionError);
  EXPECT_THROW(s.add(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(1)), k, id), PreconditionError);
  o.faceSize = 0;
  EXPECT_THROW(GlStitcher(test::glContext(), o), PreconditionError);
}

TEST(EnvironmentEstimator, GlBackendMatchesTheCpuBackend) {
  const cv::Mat pano = readPanorama(test::dataPath("panoramas/st_fagans_interior_512.hdr"));
  const CameraResponse camera = CameraResponse::reinhard(autoExposure(pano));
  const CameraIntrinsics k = CameraIntrinsics::fromHorizontalFov(80, 60, 60.0 * kPi / 180.0);
  for (EnvironmentMethod m :
       {EnvironmentMethod::Lut, EnvironmentMethod::Stitch, EnvironmentMethod::StitchLut}) {
    EnvironmentOptions o;
    o.method = m;
    // Bilinear only on both: with mipmaps GL picks a finer-than-pixel footprint's lod per texel
    // (oblique texels reach mip 1), the CPU one global downsampling factor.
    o.faceSize = 128;
    o.stitching.prefilterImage = false;
    o.camera = camera;
    EnvironmentEstimator cpu(o);
    o.backend = EnvironmentBackend::Gl;
    EnvironmentEstimator gpu(o, &test::glContext());
    for (const RigidTransform& pose : makeCameraPath(CameraPath::HandHeld, 4)) {
      const cv::Mat image = renderCameraView(pano, k, pose, camera);
      cpu.add(image, k, pose);
      gpu.add(image, k, pose);
    }
    const ToneMappedDifference d =
        toneMappedDifference(cpu.environment(), gpu.environment(), camera);
    EXPECT_LE(d.max, 1.0) << toString(m);  // 1/255
    EXPECT_LE(maxAbsDifference(cpu.coverage(), gpu.coverage()), 1e-5) << toString(m);
    EXPECT_GE(gpu.meanGpuMillisecondsPerFrame(), 0.0);
  }
  EnvironmentOptions o;
  o.backend = EnvironmentBackend::Gl;
  EXPECT_THROW(EnvironmentEstimator{o}, PreconditionError);  // no context
  EXPECT_EQ(parseEnvironmentBackend("gl"), EnvironmentBackend::Gl);
  EXPECT_THROW(parseEnvironmentBackend("vulkan"), InputError);
}

TEST(GeomrEnv, BackendGlAndAClearErrorWithoutEgl) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 3);
  const test::CliResult r =
      test::runCli({"env", dir / "seq", "--method", "stitch+lut", "--size", "32", "--backend", "gl",
                    "--out", dir / "out", "--lut-cache", "", "--quiet"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / "out/stats.json");
  const nlohmann::json stats = nlohmann::json::parse(in);
  EXPECT_EQ(stats["backend"], "gl");
  EXPECT_TRUE(stats.contains("gpu_ms_per_frame"));
  // No EGL vendor for libglvnd: no context can be made, and --backend gl says so.
  setenv("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent/egl_vendor.json", 1);
  const test::CliResult bad =
      test::runCli({"env", dir / "seq", "--method", "lut", "--size", "32", "--backend", "gl",
                    "--out", dir / "out2", "--lut-cache", ""});
  unsetenv("__EGL_VENDOR_LIBRARY_FILENAMES");
  if (bad.exitCode == 0) GTEST_SKIP() << "EGL is not libglvnd here; cannot hide it";
  EXPECT_EQ(bad.exitCode, 1);
  EXPECT_NE(bad.err.find("--backend gl"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("--backend cpu"), std::string::npos) << bad.err;
  const test::CliResult unknown = test::runCli(
      {"env", dir / "seq", "--method", "lut", "--backend", "vulkan", "--out", dir / "out3"});
  EXPECT_NE(unknown.exitCode, 0);
}

TEST(GeomrIbl, PrefilterBackendGlMatchesCpu) {
  // The same probe from both backends: mip 0 equal, mip 2 (roughness 1) within the texture
  // filtering difference of GlPrefilter.AgreesWithTheCpuPrefilterAtMidRoughness.
  test::TempDir dir;
  for (const char* backend : {"cpu", "gl"}) {
    const test::CliResult r =
        test::runCli({"ibl", "prefilter", test::dataPath("panoramas/st_fagans_interior_512.hdr"),
                      "--out", dir / backend, "--size", "32", "--levels", "3", "--irradiance-size",
                      "8", "--backend", backend, "--quiet"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  std::ifstream in(dir / "gl/probe.json");
  EXPECT_EQ(nlohmann::json::parse(in)["backend"], "gl");
  for (int mip : {0, 2}) {
    for (const char* face : {"px", "nx", "py", "ny", "pz", "nz"}) {
      const std::string name = "specular_m" + std::to_string(mip) + "_" + face + ".exr";
      const cv::Mat cpu = cv::imread(dir / ("cpu/" + name), cv::IMREAD_UNCHANGED);
      const cv::Mat gl = cv::imread(dir / ("gl/" + name), cv::IMREAD_UNCHANGED);
      ASSERT_FALSE(cpu.empty());
      ASSERT_EQ(cpu.size(), gl.size());
      // Relative to the face's peak radiance (the panorama has lamps 100x its mean).
      double peak;
      cv::minMaxLoc(cpu.reshape(1), nullptr, &peak);
      EXPECT_LE(cv::norm(cpu, gl, cv::NORM_INF) / peak, mip == 0 ? 1e-5 : 0.03) << name;
    }
  }
}

}  // namespace
}  // namespace geomr
