// Regression tests of issue 20 section A.1 and A.3: environment estimation on non-finite camera
// positions and probe positions (stitching read far outside the camera image), and LUT cache files
// with a valid header and a damaged payload (prepareMaps overflowed, apply read wild).

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/environment_estimator.hpp"
#include "geomr/environment/evaluation.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// A 64 x 48 camera (60 degrees across) and a grey linear-radiance image of it.
CameraIntrinsics smallCamera() {
  return CameraIntrinsics::fromHorizontalFov(64, 48, 60.0 * kPi / 180.0);
}
cv::Mat greyImage(const CameraIntrinsics& k) {
  return cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar::all(0.5));
}

/// Solid angle (steradians) of the texels with coverage > 0.
double coveredSolidAngle(const Cubemap& coverage) {
  double sum = 0.0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < coverage.size(); ++y)
      for (int x = 0; x < coverage.size(); ++x)
        if (coverage.faces[f].at<float>(y, x) > 0.0f)
          sum += cubeTexelSolidAngle(x, y, coverage.size());
  return sum;
}

// --- A.1: stitching on a non-finite camera or probe position

TEST(StitchingBadInput, NonFiniteCameraTranslationIsAPreconditionError) {
  StitchingOptions o;
  o.faceSize = 16;
  Stitcher stitcher(o);
  const CameraIntrinsics k = smallCamera();
  const cv::Mat image = greyImage(k);
  // 1e39 m is a finite double but infinite as a float: the value of the pose file.
  for (double t : {kNaN, kInf, -kInf, 1e39}) {
    const RigidTransform pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.0, t, 0.0));
    EXPECT_THROW(stitcher.add(image, k, pose), PreconditionError) << "translation " << t;
  }
  Eigen::Matrix3d nanRotation = Eigen::Matrix3d::Identity();
  nanRotation(1, 2) = kNaN;
  EXPECT_THROW(stitcher.add(image, k, RigidTransform(nanRotation, Eigen::Vector3d::Zero())),
               PreconditionError);
  // Nothing was blended in.
  EXPECT_EQ(stitcher.frames(), 0u);
  for (const cv::Mat& face : stitcher.coverage().faces) EXPECT_EQ(cv::countNonZero(face), 0);
}

TEST(StitchingBadInput, TheErrorNamesTheCameraPosition) {
  StitchingOptions o;
  o.faceSize = 16;
  Stitcher stitcher(o);
  const CameraIntrinsics k = smallCamera();
  try {
    stitcher.add(greyImage(k), k,
                 RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1e39, 0.0, 0.0)));
    FAIL() << "no error";
  } catch (const PreconditionError& e) {
    EXPECT_NE(std::string(e.what()).find("1e+39"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
}

TEST(StitchingBadInput, NonFiniteProbePositionIsAPreconditionError) {
  for (double p : {kNaN, kInf}) {
    StitchingOptions o;
    o.faceSize = 16;
    o.probePosition = Eigen::Vector3d(0.0, 0.0, p);
    EXPECT_THROW(o.validate(), PreconditionError);
    EXPECT_THROW(Stitcher{o}, PreconditionError);
    EnvironmentOptions eo;
    eo.method = EnvironmentMethod::Stitch;
    eo.faceSize = 16;
    eo.stitching.probePosition = o.probePosition;
    EXPECT_THROW(EnvironmentEstimator{eo}, PreconditionError);
  }
  StitchingOptions o;
  o.farPlane = kInf;
  EXPECT_THROW(o.validate(), PreconditionError);
}

TEST(StitchingBadInput, NonFiniteFocalLengthIsAPreconditionError) {
  StitchingOptions o;
  o.faceSize = 16;
  Stitcher stitcher(o);
  CameraIntrinsics k = smallCamera();
  const cv::Mat image = greyImage(k);
  for (double fx : {kNaN, kInf}) {
    k.fx = fx;
    EXPECT_THROW(stitcher.add(image, k, RigidTransform::identity()), PreconditionError);
  }
}

TEST(StitchingBadInput, EstimatorRejectsANonFinitePoseForEveryStitchingMethod) {
  // The path of `geomr env` and of `render` with an estimated environment.
  const CameraIntrinsics k = smallCamera();
  const cv::Mat rgb(k.height, k.width, CV_8UC3, cv::Scalar::all(128));
  const RigidTransform far(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1e39, 0.0, 0.0));
  for (EnvironmentMethod m : {EnvironmentMethod::Stitch, EnvironmentMethod::StitchLut}) {
    EnvironmentOptions o;
    o.method = m;
    o.faceSize = 16;
    EnvironmentEstimator est(o);
    EXPECT_THROW(est.add(rgb, k, far), PreconditionError) << toString(m);
  }
}

TEST(StitchingBadInput, AFarButFiniteCameraCoversAlmostNothing) {
  // A camera 1e30 m from the probe (finite in float): its far-plane quad, 100 m across at 1e30 m,
  // subtends about (100 / 1e30)^2 sr. The float arithmetic of the texel loop loses every digit
  // there (NaN and infinite texel coordinates): the fetch must stay inside the image.
  StitchingOptions o;
  o.faceSize = 32;
  Stitcher stitcher(o);
  const CameraIntrinsics k = smallCamera();
  for (const Eigen::Vector3d& t : {Eigen::Vector3d(1e30, 0, 0), Eigen::Vector3d(0, 0, -1e30),
                                   Eigen::Vector3d(3e37, -3e37, 3e37)}) {
    ASSERT_NO_THROW(stitcher.add(greyImage(k), k, RigidTransform(Eigen::Matrix3d::Identity(), t)));
  }
  EXPECT_LE(coveredSolidAngle(stitcher.coverage()), 4.0 * kPi * 0.01);  // sr, 1 % of the sphere
  for (int f = 0; f < 6; ++f) {
    EXPECT_TRUE(cv::checkRange(stitcher.premultiplied().faces[f])) << "face " << f;
    EXPECT_TRUE(cv::checkRange(stitcher.coverage().faces[f], true, nullptr, 0.0, 1.0 + 1e-6));
  }
}

TEST(StitchingBadInput, OnePixelWideImageIsReadInBounds) {
  // bilinear() used x0 = min(int(u), cols - 2) = -1 for one column.
  StitchingOptions o;
  o.faceSize = 8;
  o.prefilterImage = false;
  Stitcher stitcher(o);
  const CameraIntrinsics k = CameraIntrinsics::fromFocal(1, 48, 40.0, 40.0, 0.0, 23.5);
  stitcher.add(cv::Mat(48, 1, CV_32FC3, cv::Scalar::all(0.25)), k, RigidTransform::identity());
  // Wherever anything was blended in, the radiance is the image's 0.25 (colour / coverage).
  const Cubemap radiance = stitcher.radiance();
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x)
        if (stitcher.coverage().faces[f].at<float>(y, x) > 1e-3f) {
          EXPECT_NEAR(radiance.faces[f].at<cv::Vec3f>(y, x)[0], 0.25f, 1e-4f);
        }
}

TEST(EvaluationBadInput, RenderCameraViewRejectsNonFinitePoseAndIntrinsics) {
  // A NaN ray direction reached sampleEquirect as a NaN pixel coordinate.
  const cv::Mat pano(16, 32, CV_32FC3, cv::Scalar::all(0.5));
  const CameraIntrinsics k = smallCamera();
  const RigidTransform nanPose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(kNaN, 0, 0));
  EXPECT_THROW(renderCameraView(pano, k, nanPose, CameraResponse{}), PreconditionError);
  EXPECT_THROW(
      renderCameraView(pano, k, RigidTransform(Eigen::Matrix3d::Zero(), Eigen::Vector3d::Zero()),
                       CameraResponse{}),
      PreconditionError);
  CameraIntrinsics bad = k;
  bad.fy = kNaN;
  EXPECT_THROW(renderCameraView(pano, bad, RigidTransform::identity(), CameraResponse{}),
               PreconditionError);
}

// --- A.3: damaged LUT cache files

/// Overwrites the `count` float32 texel coordinates from float index `first` of the payload (the
/// file's last 6 N^2 * 2 floats) of the LUT file `path` with `value`.
void damagePayload(const fs::path& path, int faceSize, std::size_t first, std::size_t count,
                   float value) {
  const std::uintmax_t payload = 6ull * faceSize * faceSize * 2 * sizeof(float);
  const std::uintmax_t size = fs::file_size(path);
  ASSERT_GT(size, payload);
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(size - payload + first * sizeof(float)));
  const std::vector<float> values(count, value);
  f.write(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  ASSERT_TRUE(f.good());
}

double maxDifference(const Cubemap& a, const Cubemap& b) {
  double worst = 0.0;
  for (int f = 0; f < 6; ++f)
    worst = std::max(worst, cv::norm(a.faces[f], b.faces[f], cv::NORM_INF));
  return worst;
}

TEST(LookupTextureBadInput, NanPayloadIsRebuiltLikeAFreshTable) {
  TempDir dir;
  SingleImageOptions o;
  o.faceSize = 32;
  const cv::Size image(80, 60);
  const std::string cache = dir / "cache";
  LookupTexture::loadOrBuild(image, o, cache);
  const fs::path file = fs::path(cache) / LookupTexture::cacheFileName(image, o);
  // NaN at the first texel of face 0 and across a row of face 3 (the header stays valid).
  damagePayload(file, o.faceSize, 0, 2, std::numeric_limits<float>::quiet_NaN());
  damagePayload(file, o.faceSize, 3 * 32 * 32 * 2 + 40, 64,
                std::numeric_limits<float>::quiet_NaN());
  try {
    LookupTexture::load(file.string());
    FAIL() << "a NaN payload was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
  }

  LutCacheStatus status;
  const LookupTexture rebuilt = LookupTexture::loadOrBuild(image, o, cache, &status);
  EXPECT_FALSE(status.loaded);
  EXPECT_EQ(status.file, file.string());
  EXPECT_NE(status.damage.find(file.string()), std::string::npos) << status.damage;
  EXPECT_NE(status.damage.find("nan"), std::string::npos) << status.damage;
  const LookupTexture fresh = LookupTexture::build(image, o);
  EXPECT_EQ(maxDifference(rebuilt.coordinates(), fresh.coordinates()), 0.0);
  const cv::Mat camera(image, CV_32FC3, cv::Scalar(0.2, 0.4, 0.8));
  EXPECT_EQ(maxDifference(rebuilt.apply(camera), fresh.apply(camera)), 0.0);

  // The file was replaced: the next run loads it, with no complaint.
  const LookupTexture again = LookupTexture::loadOrBuild(image, o, cache, &status);
  EXPECT_TRUE(status.loaded);
  EXPECT_TRUE(status.damage.empty()) << status.damage;
  EXPECT_EQ(maxDifference(again.coordinates(), fresh.coordinates()), 0.0);
  for (const auto& e : fs::directory_iterator(cache)) {
    EXPECT_EQ(e.path(), file) << "left behind: " << e.path();  // no temporary file
  }
}

TEST(LookupTextureBadInput, InfiniteAndHugeCoordinatesAreDamageToo) {
  TempDir dir;
  SingleImageOptions o;
  o.faceSize = 16;
  const cv::Size image(40, 30);
  for (float bad : {std::numeric_limits<float>::infinity(), -1e30f, 3.0f}) {
    LookupTexture::loadOrBuild(image, o, dir / "cache");
    const fs::path file = fs::path(dir / "cache") / LookupTexture::cacheFileName(image, o);
    damagePayload(file, o.faceSize, 5 * 16 * 16 * 2 + 7, 1, bad);
    EXPECT_THROW(LookupTexture::load(file.string()), InputError) << bad;
    LutCacheStatus status;
    LookupTexture::loadOrBuild(image, o, dir / "cache", &status);
    EXPECT_FALSE(status.loaded) << bad;
    EXPECT_FALSE(status.damage.empty()) << bad;
  }
}

TEST(LookupTextureBadInput, BorderCoordinatesReadTheBorderPixels) {
  // The accepted extremes -1 and 2 lie a whole image outside; with border replication they read
  // the first and the last pixel, inside the image (apply reads no further than the corners).
  TempDir dir;
  SingleImageOptions o;
  o.faceSize = 8;
  const cv::Size image(10, 6);
  const std::string path = dir / "lut.geomrlut";
  LookupTexture::build(image, o).save(path);
  cv::Mat camera(image, CV_32FC3);
  for (int v = 0; v < image.height; ++v)
    for (int u = 0; u < image.width; ++u) camera.at<cv::Vec3f>(v, u) = cv::Vec3f(u, v, 1.0f);
  for (const auto& [value, expected] :
       {std::pair{-1.0f, cv::Vec3f(0, 0, 1)}, std::pair{2.0f, cv::Vec3f(9, 5, 1)}}) {
    damagePayload(path, o.faceSize, 0, 6 * 8 * 8 * 2, value);
    const Cubemap out = LookupTexture::load(path).apply(camera);
    for (int f = 0; f < 6; ++f)
      EXPECT_LE(cv::norm(out.faces[f], cv::Mat(out.faces[f].size(), CV_32FC3, cv::Scalar(expected)),
                         cv::NORM_INF),
                1e-6)
          << value;
  }
}

/// Overwrites the int32 at byte `offset` of the file `path` (a LUT header field: width at 12,
/// height at 16, face size at 20).
void patchInt32(const std::string& path, std::streamoff offset, std::int32_t value) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(offset);
  f.write(reinterpret_cast<const char*>(&value), sizeof value);
  ASSERT_TRUE(f.good());
}

TEST(LookupTextureBadInput, HeaderSizesThatOverflowOrExceedTheFileAreRefused) {
  // Found by fuzz/fuzz_lut_cache: the image-size check computed 3 * width * height in 64 bits,
  // which overflows for sides near 2^31 (undefined behaviour; the wrapped product passed as
  // addressable and later tap offsets would wrap). A valid table with its image size patched
  // to 2^31 - 1 squared must be refused as implausible.
  TempDir dir;
  SingleImageOptions o;
  o.faceSize = 8;
  const std::string path = dir / "lut.geomrlut";
  for (const auto& [width, height] : {std::pair{std::numeric_limits<std::int32_t>::max(),
                                                std::numeric_limits<std::int32_t>::max()},
                                      std::pair{1987444744, 1987475062}}) {
    LookupTexture::build(cv::Size(8, 6), o).save(path);
    patchInt32(path, 12, width);
    patchInt32(path, 16, height);
    const std::string msg = test::inputErrorOf([&] { LookupTexture::load(path); });
    EXPECT_NE(msg.find("'" + path + "': implausible header"), std::string::npos) << msg;
  }
  // A header announcing the largest face (8192: 3.2 GB of coordinates) in a file of 3 KB is
  // refused before anything is allocated, with the sizes in the message.
  LookupTexture::build(cv::Size(8, 6), o).save(path);
  patchInt32(path, 20, 8192);
  const std::string msg = test::inputErrorOf([&] { LookupTexture::load(path); });
  EXPECT_NE(msg.find("'" + path + "' is truncated (" + std::to_string(fs::file_size(path)) +
                     " bytes, its header announces 3221225504)"),
            std::string::npos)
      << msg;
}

// --- panoramas

TEST(PanoramaBadInput, NonFiniteRadianceIsAnInputErrorWithItsCountAndFirstPixel) {
  // Issue 20 C: a NaN or infinite texel would spread through every prefiltered level and
  // every SH coefficient of the probe; GeoMR refuses the file and says where to look.
  TempDir dir;
  cv::Mat rgb(16, 32, CV_32FC3, cv::Scalar(0.5, 0.25, 1.0));
  rgb.at<cv::Vec3f>(3, 5)[0] = std::numeric_limits<float>::quiet_NaN();
  rgb.at<cv::Vec3f>(3, 5)[2] = std::numeric_limits<float>::quiet_NaN();
  rgb.at<cv::Vec3f>(9, 20)[1] = std::numeric_limits<float>::infinity();
  const std::string path = dir / "nan.exr";
  writeImageAtomic(path, rgb);
  const std::string msg = test::inputErrorOf([&] { readPanorama(path); });
  EXPECT_NE(msg.find("panorama '" + path +
                     "' has 3 NaN or infinite values (the first at pixel x = 5, y = 3)"),
            std::string::npos)
      << msg;
}

TEST(PanoramaBadInput, NegativeRadianceIsClampedToZeroAndCounted) {
  TempDir dir;
  cv::Mat rgb(16, 32, CV_32FC3, cv::Scalar(0.5, 0.25, 1.0));
  rgb.at<cv::Vec3f>(0, 0) = cv::Vec3f(-0.5f, 0.25f, -2.0f);
  rgb.at<cv::Vec3f>(15, 31)[1] = -1.0f;
  const std::string path = dir / "negative.exr";
  writeImageAtomic(path, rgb);
  PanoramaReadStats stats;
  const cv::Mat read = readPanorama(path, &stats);
  EXPECT_EQ(stats.negativeClamped, 3u);
  EXPECT_EQ(read.at<cv::Vec3f>(0, 0), cv::Vec3f(0.0f, 0.25f, 0.0f));
  EXPECT_EQ(read.at<cv::Vec3f>(15, 31), cv::Vec3f(0.5f, 0.0f, 1.0f));
  EXPECT_EQ(read.at<cv::Vec3f>(7, 7), cv::Vec3f(0.5f, 0.25f, 1.0f));  // untouched
}

TEST(PanoramaBadInput, TheCommandsWarnAboutClampedValuesAndRefuseNaN) {
  TempDir dir;
  cv::Mat rgb(16, 32, CV_32FC3, cv::Scalar(0.5, 0.25, 1.0));
  rgb.at<cv::Vec3f>(2, 3) = cv::Vec3f(-0.5f, 0.25f, -2.0f);
  writeImageAtomic(dir / "negative.exr", rgb);
  const test::CliResult ok = test::runCli({"ibl", "prefilter", dir / "negative.exr", "--out",
                                           dir / "probe", "--size", "8", "--levels", "2"});
  EXPECT_EQ(ok.exitCode, 0) << ok.err;
  EXPECT_NE(ok.err.find("warning: panorama '" + (dir / "negative.exr") +
                        "': 2 negative values clamped to 0"),
            std::string::npos)
      << ok.err;
  rgb.at<cv::Vec3f>(4, 5)[1] = std::numeric_limits<float>::quiet_NaN();
  writeImageAtomic(dir / "nan.exr", rgb);
  const test::CliResult bad =
      test::runCli({"ibl", "prefilter", dir / "nan.exr", "--out", dir / "probe2"});
  EXPECT_EQ(bad.exitCode, 1);
  EXPECT_NE(bad.err.find("has 1 NaN or infinite values (the first at pixel x = 5, y = 4)"),
            std::string::npos)
      << bad.err;
  EXPECT_FALSE(fs::exists(dir / "probe2"));
}

// --- geomr env

/// A 7-Scenes copy of 2 frames in `dir`/seq.
std::string sequence(const TempDir& dir) {
  test::copySevenScenes(dir / "seq", 2);
  return dir / "seq";
}

TEST(GeomrEnvBadInput, NonFiniteOrFarProbeIsAUsageError) {
  TempDir dir;
  const std::string seq = sequence(dir);
  for (const std::vector<std::string>& probe : {std::vector<std::string>{"nan", "0", "0"},
                                                {"0", "inf", "0"},
                                                {"0", "0", "1e39"},
                                                {"-2e4", "0", "0"}}) {
    const test::CliResult r =
        test::runCli({"env", seq, "--method", "stitch", "--size", "16", "--out", dir / "out",
                      "--probe", probe[0], probe[1], probe[2], "--lut-cache", ""});
    EXPECT_EQ(r.exitCode, 2) << probe[0] << " " << probe[1] << " " << probe[2] << ": " << r.err;
    EXPECT_NE(r.err.find("--probe"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "out"));
  }
  // The one-value form is refused as well (three values expected).
  const test::CliResult r =
      test::runCli({"env", seq, "--method", "stitch", "--out", dir / "out", "--probe", "nan"});
  EXPECT_EQ(r.exitCode, 2) << r.err;
  EXPECT_FALSE(fs::exists(dir / "out"));
  // The bound itself is accepted.
  const test::CliResult ok =
      test::runCli({"env", seq, "--method", "stitch", "--size", "16", "--out", dir / "ok",
                    "--probe", "1e4", "0", "-1e4", "--lut-cache", "", "--quiet"});
  EXPECT_EQ(ok.exitCode, 0) << ok.err;
}

TEST(GeomrEnvBadInput, PoseTranslationInfiniteAsAFloatFailsCleanly) {
  TempDir dir;
  const std::string seq = sequence(dir);
  std::ofstream(fs::path(seq) / test::frameName(1, "pose.txt"))
      << "1 0 0 1e39\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  for (const char* method : {"stitch", "stitch+lut"}) {
    const test::CliResult r = test::runCli({"env", seq, "--method", method, "--size", "16", "--out",
                                            dir / "out", "--lut-cache", dir / "cache"});
    EXPECT_EQ(r.exitCode, 1) << method << ": " << r.err;
    EXPECT_NE(r.err.find("pose"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
  }
}

TEST(GeomrEnvBadInput, DamagedLutCacheIsRebuiltWithOneWarning) {
  TempDir dir;
  const std::string seq = sequence(dir);
  const std::vector<std::string> args = {"env", seq,           "--method",    "lut",   "--size",
                                         "16",  "--lut-cache", dir / "cache", "--out", dir / "out"};
  ASSERT_EQ(test::runCli(args).exitCode, 0);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir / "cache")) files.push_back(e.path());
  ASSERT_EQ(files.size(), 1u);
  damagePayload(files[0], 16, 100, 50, std::numeric_limits<float>::quiet_NaN());

  for (const char* method : {"lut", "stitch+lut"}) {
    std::vector<std::string> run = args;
    run[3] = method;
    const test::CliResult r = test::runCli(run);
    ASSERT_EQ(r.exitCode, 0) << method << ": " << r.err;
    // The first run after the damage warns, naming the file, once; the rebuilt file is good.
    const std::string warning = "warning: damaged LUT cache file rebuilt: ";
    const std::size_t at = r.err.find(warning);
    if (std::string(method) == "lut") {
      ASSERT_NE(at, std::string::npos) << r.err;
      EXPECT_EQ(r.err.find(warning, at + 1), std::string::npos) << r.err;
      const std::string line = r.err.substr(at, r.err.find('\n', at) - at);
      EXPECT_NE(line.find("'" + files[0].string() + "'"), std::string::npos) << line;
    } else {
      EXPECT_EQ(at, std::string::npos) << r.err;
    }
  }
  EXPECT_NO_THROW(LookupTexture::load(files[0].string()));
}

}  // namespace
}  // namespace geomr
