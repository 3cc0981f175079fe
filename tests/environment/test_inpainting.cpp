// Neural panorama completion and the pull-push baseline (docs/design.md section 9.4).

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/environment/inpainting.hpp"
#include "geomr/environment/pull_push.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

std::string modelPath() { return test::dataPath("models/inpainting.onnx"); }
std::string testData(const std::string& name) {
  return std::string(GEOMR_TEST_DATA_DIR) + "/environment/" + name;
}

/// A smooth, strictly positive HDR panorama: sky brighter than ground, a warm blob.
cv::Mat syntheticPanorama(int width) {
  const int height = width / 2;
  cv::Mat p(height, width, CV_32FC3);
  for (int v = 0; v < height; ++v) {
    const double theta = M_PI / 2 - M_PI * (v + 0.5) / height;
    for (int u = 0; u < width; ++u) {
      const double phi = 2 * M_PI * (u + 0.5) / width - M_PI;
      const double sky = 0.5 + 0.5 * std::sin(theta);
      const double blob = std::exp(-((phi - 0.5) * (phi - 0.5) + theta * theta) * 4);
      p.at<cv::Vec3f>(v, u) = cv::Vec3f(static_cast<float>(0.2 + sky + 2 * blob),
                                        static_cast<float>(0.2 + 1.2 * sky + blob),
                                        static_cast<float>(0.3 + 1.5 * sky));
    }
  }
  return p;
}

/// 255 outside a few elliptic holes (about a third of the panorama), 0 inside.
cv::Mat holeMask(cv::Size size) {
  cv::Mat m(size, CV_8UC1, cv::Scalar(255));
  const double s = size.width / 256.0;
  cv::ellipse(m, cv::Point(int(60 * s), int(30 * s)), cv::Size(int(40 * s), int(22 * s)), 0, 0, 360,
              cv::Scalar(0), cv::FILLED);
  cv::ellipse(m, cv::Point(int(180 * s), int(90 * s)), cv::Size(int(50 * s), int(25 * s)), 20, 0,
              360, cv::Scalar(0), cv::FILLED);
  cv::rectangle(m, cv::Rect(0, 0, size.width, int(12 * s)), cv::Scalar(0), cv::FILLED);
  return m;
}

/// Largest |a - b| over all channels of the pixels where `where` (CV_8UC1) is non-zero (all
/// pixels when empty). NaN differences count as infinite.
double maxAbsDiff(const cv::Mat& a, const cv::Mat& b, const cv::Mat& where = cv::Mat()) {
  EXPECT_EQ(a.size(), b.size());
  EXPECT_EQ(a.type(), b.type());
  const int n = a.channels();
  double worst = 0;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (!where.empty() && !where.at<unsigned char>(y, x)) continue;
      for (int k = 0; k < n; ++k) {
        const double d = std::abs(double(pa[x * n + k]) - pb[x * n + k]);
        worst = std::isnan(d) ? INFINITY : std::max(worst, d);
      }
    }
  }
  return worst;
}

/// Largest |a - b| / b over all pixels and channels.
double maxRelDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat rel;
  cv::divide(cv::abs(a - b), b, rel);
  double worst = 0;
  cv::minMaxLoc(rel.reshape(1), nullptr, &worst);
  return worst;
}

class InpainterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cv::setNumThreads(1);
    sInpainter = new Inpainter(modelPath());
  }
  static void TearDownTestSuite() {
    delete sInpainter;
    sInpainter = nullptr;
  }
  static Inpainter* sInpainter;
};
Inpainter* InpainterTest::sInpainter = nullptr;

TEST_F(InpainterTest, OnnxOutputMatchesPyTorchOnFixedInput) {
  // Written by tools/train_inpainting/export_onnx.py from the PyTorch generator.
  cv::Mat tone8 = cv::imread(testData("onnx_input_tone.png"), cv::IMREAD_COLOR);
  cv::Mat mask8 = cv::imread(testData("onnx_input_mask.png"), cv::IMREAD_GRAYSCALE);
  cv::Mat expected16 = cv::imread(testData("onnx_expected.png"), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(tone8.empty());
  ASSERT_FALSE(mask8.empty());
  ASSERT_EQ(expected16.type(), CV_16UC3);
  cv::cvtColor(tone8, tone8, cv::COLOR_BGR2RGB);
  cv::cvtColor(expected16, expected16, cv::COLOR_BGR2RGB);
  // The tone image's holes are already filled by pull-push, as Inpainter::complete does.
  cv::Mat tone;
  tone8.convertTo(tone, CV_32F, 1.0 / 255);
  const cv::Mat out = sInpainter->forward(packNetworkInput(tone, mask8));
  const int plane = kNetworkWidth * kNetworkHeight;
  const float* o = out.ptr<float>();
  double worst = 0;
  for (int y = 0; y < kNetworkHeight; ++y) {
    for (int x = 0; x < kNetworkWidth; ++x) {
      for (int c = 0; c < 3; ++c) {
        const double expected = expected16.at<cv::Vec3w>(y, x)[c] / 65535.0 * 2.0 - 1.0;
        const double got = std::clamp(o[c * plane + y * kNetworkWidth + x], -1.f, 1.f);
        worst = std::max(worst, std::abs(got - expected));
      }
    }
  }
  // 16-bit storage of the expected values adds at most 1.5e-5.
  EXPECT_LT(worst, 1e-3) << "OpenCV DNN and PyTorch disagree (in units of the [-1, 1] output)";
}

TEST(NetworkInput, PlanarRgbAsTwoTMinusOneThenTheMask) {
  // The layout tools/train_inpainting/train.py (Sampler.batch) feeds the generator: N C H W,
  // channels 2t - 1 of R, G, B, then known = 1 / hole = 0.
  cv::Mat tone(kNetworkHeight, kNetworkWidth, CV_32FC3, cv::Scalar(0.25, 0.5, 1.0));
  tone.at<cv::Vec3f>(7, 11) = cv::Vec3f(0.0f, 0.75f, 0.125f);
  cv::Mat known(tone.size(), CV_8UC1, cv::Scalar(255));
  known.at<unsigned char>(7, 11) = 0;
  const cv::Mat blob = packNetworkInput(tone, known);
  ASSERT_EQ(blob.dims, 4);
  ASSERT_EQ(blob.type(), CV_32F);
  const int dims[] = {1, 4, kNetworkHeight, kNetworkWidth};
  for (int d = 0; d < 4; ++d) EXPECT_EQ(blob.size[d], dims[d]);
  const float* b = blob.ptr<float>();
  const int plane = kNetworkWidth * kNetworkHeight;
  const int i = 7 * kNetworkWidth + 11, j = 100 * kNetworkWidth + 200;
  const float atHole[4] = {-1.0f, 0.5f, -0.75f, 0.0f}, elsewhere[4] = {-0.5f, 0.0f, 1.0f, 1.0f};
  for (int c = 0; c < 4; ++c) {
    EXPECT_EQ(b[c * plane + i], atHole[c]) << "channel " << c;  // exact in binary floating point
    EXPECT_EQ(b[c * plane + j], elsewhere[c]) << "channel " << c;
  }
}

TEST(PullPush, MatchesTheTrainingScriptsPullPush) {
  // onnx_input_tone.png holds, in its holes, the pull-push fill that
  // tools/train_inpainting/panorama_data.py computed from the unquantised known tones; the
  // network was trained on that fill. The C++ fill of the 8-bit known pixels must agree: pull-push
  // is a convex combination, so 8-bit input and output rounding leave at most 1/255.
  cv::Mat tone8 = cv::imread(testData("onnx_input_tone.png"), cv::IMREAD_COLOR);
  const cv::Mat mask8 = cv::imread(testData("onnx_input_mask.png"), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(tone8.empty());
  ASSERT_FALSE(mask8.empty());
  cv::Mat tone;
  tone8.convertTo(tone, CV_32F, 1.0 / 255);
  const cv::Mat filled = pullPushFill(tone, mask8);
  EXPECT_LE(maxAbsDiff(filled, tone, mask8 == 0), 1.0 / 255 + 1e-6);
}

TEST_F(InpainterTest, KnownPixelsAreUnchangedAndHolesFilled) {
  const cv::Mat pano = syntheticPanorama(512);
  const cv::Mat mask = holeMask(pano.size());
  cv::Mat input = pano.clone();
  input.setTo(cv::Scalar::all(std::nan("")), mask == 0);  // holes must never be read
  const cv::Mat out = sInpainter->complete(input, mask);
  ASSERT_EQ(out.size(), pano.size());
  ASSERT_EQ(out.type(), CV_32FC3);
  EXPECT_EQ(maxAbsDiff(out, pano, mask), 0.0) << "known pixels must be bit-identical";
  EXPECT_TRUE(cv::checkRange(out)) << "holes must be filled with finite values";
  // The fill stays in the radiance range of the panorama (0.2 .. 3.2), within a factor 3.
  double lo = 0, hi = 0;
  cv::minMaxLoc(out.reshape(1), &lo, &hi);
  EXPECT_GT(lo, 0.2 / 3);
  EXPECT_LT(hi, 3.2 * 3);
}

TEST_F(InpainterTest, AllKnownMaskReturnsTheInput) {
  const cv::Mat pano = syntheticPanorama(256);
  const cv::Mat mask(pano.size(), CV_8UC1, cv::Scalar(255));
  EXPECT_EQ(maxAbsDiff(sInpainter->complete(pano, mask), pano), 0.0);
  EXPECT_EQ(maxAbsDiff(completePullPush(pano, mask), pano), 0.0);
}

TEST_F(InpainterTest, AllUnknownMaskGivesFinitePlausiblePanorama) {
  const cv::Mat pano(128, 256, CV_32FC3, cv::Scalar::all(std::nan("")));
  const cv::Mat mask(pano.size(), CV_8UC1, cv::Scalar(0));
  const cv::Mat out = sInpainter->complete(pano, mask);
  ASSERT_TRUE(cv::checkRange(out));
  double lo = 0, hi = 0;
  cv::minMaxLoc(out.reshape(1), &lo, &hi);
  EXPECT_GE(lo, 0.0);
  // Scaled to a geometric-mean luminance of 0.18: a plausible mean, not black, not blown out.
  const cv::Scalar mean = cv::mean(out);
  const double lum = luminance709(mean);
  EXPECT_GT(lum, 0.18 / 10);
  EXPECT_LT(lum, 0.18 * 30);
  EXPECT_THROW(completePullPush(pano, mask), PreconditionError);
}

TEST_F(InpainterTest, WrongSizesAndTypesArePreconditionErrors) {
  const cv::Mat pano = syntheticPanorama(256);
  const cv::Mat mask(pano.size(), CV_8UC1, cv::Scalar(255));
  EXPECT_THROW(sInpainter->complete(pano(cv::Rect(0, 0, 200, 128)).clone(),
                                    mask(cv::Rect(0, 0, 200, 128)).clone()),
               PreconditionError);  // not 2:1
  EXPECT_THROW(sInpainter->complete(pano, cv::Mat(64, 128, CV_8UC1, cv::Scalar(255))),
               PreconditionError);  // mask of another size
  EXPECT_THROW(sInpainter->complete(pano, cv::Mat(pano.size(), CV_32FC1, cv::Scalar(1))),
               PreconditionError);  // mask not 8-bit
  cv::Mat bytes;
  pano.convertTo(bytes, CV_8UC3, 100);
  EXPECT_THROW(sInpainter->complete(bytes, mask), PreconditionError);  // not linear float
  try {
    sInpainter->complete(pano, cv::Mat(64, 128, CV_8UC1, cv::Scalar(255)));
    ADD_FAILURE() << "a mask of another size must be rejected";
  } catch (const PreconditionError& e) {
    EXPECT_NE(std::string(e.what()).find("128 x 64"), std::string::npos) << e.what();
  }
  // The network input is packed at the network size (256 x 128) only.
  const cv::Mat large = syntheticPanorama(512);
  EXPECT_THROW(packNetworkInput(large, cv::Mat(large.size(), CV_8UC1, cv::Scalar(255))),
               PreconditionError);
  EXPECT_THROW(packNetworkInput(pano, pano), PreconditionError);  // the mask is not CV_8UC1
}

TEST(InpainterModel, NetworkWithoutCorrectionReproducesPullPush) {
  // identity_inpainting.onnx returns its RGB input: the pull-push pre-fill, uncorrected. Then
  // complete() must equal the baseline at full resolution: the correction upsampled onto the
  // full-resolution fill is zero, known pixels are untouched.
  Inpainter identity(testData("identity_inpainting.onnx"));
  const cv::Mat pano = syntheticPanorama(512);
  const cv::Mat mask = holeMask(pano.size());
  const cv::Mat viaNetwork = identity.complete(pano, mask);
  const cv::Mat baseline = completePullPush(pano, mask);
  // Radiance 0.2 .. 3.2; float rounding of the tone round trip only.
  EXPECT_LT(maxAbsDiff(viaNetwork, baseline), 1e-5);
}

TEST(InpainterModel, MissingOrBrokenModelIsAnInputError) {
  EXPECT_THROW(Inpainter("/nonexistent/inpainting.onnx"), InputError);
  EXPECT_THROW(Inpainter(""), InputError);
  test::TempDir dir;
  test::writeText(dir / "broken.onnx", "this is not a protobuf");
  try {
    Inpainter bad(dir / "broken.onnx");
    FAIL() << "a broken model must not load";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.onnx"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// Pull-push

TEST(PullPush, ContinuesALinearRampIntoHolesAndKeepsKnownPixels) {
  // f(x, y) = 0.01 x + 0.02 y on a 128 x 96 grid (range 0 .. 3.2); no wrap (a plane, not a
  // panorama). Holes: a disc of radius 12 px and a 20 x 10 px box.
  const int w = 128, h = 96;
  cv::Mat ramp(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) ramp.at<float>(y, x) = 0.01f * x + 0.02f * y;
  cv::Mat known(h, w, CV_8UC1, cv::Scalar(255));
  cv::circle(known, cv::Point(40, 40), 12, cv::Scalar(0), cv::FILLED);
  cv::rectangle(known, cv::Rect(80, 60, 20, 10), cv::Scalar(0), cv::FILLED);
  cv::Mat input = ramp.clone();
  input.setTo(std::nan(""), known == 0);
  PullPushOptions o;
  o.wrapHorizontal = false;
  const cv::Mat out = pullPushFill(input, known, o);
  EXPECT_EQ(maxAbsDiff(out, ramp, known), 0.0);
  // Inside the holes the fill is within 0.05 of the ramp (the ramp spans 0.24 across the disc).
  EXPECT_LT(maxAbsDiff(out, ramp, known == 0), 0.05);
}

TEST(PullPush, ConstantStaysConstantWithWrapAndSoftWeights) {
  cv::Mat img(64, 128, CV_32FC3, cv::Scalar(0.5, 1.0, 2.0));
  cv::Mat w(img.size(), CV_32FC1, cv::Scalar(0.f));
  w(cv::Rect(0, 20, 10, 10)).setTo(1.f);
  w(cv::Rect(120, 40, 8, 4)).setTo(0.3f);  // partly trusted pixels across the seam
  const cv::Mat out = pullPushFill(img, w);
  EXPECT_LT(maxAbsDiff(out, img), 1e-6);
}

TEST(PullPush, RejectsBadInput) {
  EXPECT_THROW(pullPushFill(cv::Mat(), cv::Mat()), PreconditionError);
  const cv::Mat img(8, 16, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(pullPushFill(img, cv::Mat(8, 16, CV_8UC1, cv::Scalar(0))), PreconditionError);
  EXPECT_THROW(pullPushFill(img, cv::Mat(4, 16, CV_8UC1, cv::Scalar(255))), PreconditionError);
}

TEST(PullPush, PanoramaCompletionKeepsKnownPixelsAndFillsSmoothly) {
  const cv::Mat pano = syntheticPanorama(256);
  const cv::Mat mask = holeMask(pano.size());
  const cv::Mat out = completePullPush(pano, mask);
  EXPECT_EQ(maxAbsDiff(out, pano, mask), 0.0);
  // Pull-push fills with convex combinations of known values (in the tone domain, a monotone
  // map of radiance), so each channel of the fill lies within that channel's known range.
  std::vector<cv::Mat> inC, outC;
  cv::split(pano, inC);
  cv::split(out, outC);
  for (int c = 0; c < 3; ++c) {
    double klo = 0, khi = 0, flo = 0, fhi = 0;
    cv::minMaxLoc(inC[c], &klo, &khi, nullptr, nullptr, mask);
    cv::minMaxLoc(outC[c], &flo, &fhi, nullptr, nullptr, mask == 0);
    EXPECT_GE(flo, klo * (1 - 1e-5)) << "channel " << c;
    EXPECT_LE(fhi, khi * (1 + 1e-5)) << "channel " << c;
  }
}

TEST(ToneMapping, RoundTripsAndMapsTheGeometricMeanTo034) {
  cv::Mat x(4, 8, CV_32FC3, cv::Scalar(0.7f, 0.7f, 0.7f));
  x.at<cv::Vec3f>(1, 2) = cv::Vec3f(5.f, 0.01f, 40.f);
  const cv::Mat all(x.size(), CV_8UC1, cv::Scalar(255));
  const cv::Mat grey(x.size(), CV_32FC3, cv::Scalar::all(0.7f));
  const float s = ToneMapping::exposureScale(grey, all);
  EXPECT_NEAR(s, 18.f / 0.7f, 1e-3f);
  const cv::Mat t = ToneMapping::toTone(grey, s);
  EXPECT_NEAR(t.at<cv::Vec3f>(0, 0)[0], std::log1p(18.f) / std::log1p(6400.f), 1e-6);
  const cv::Mat back = ToneMapping::fromTone(ToneMapping::toTone(x, s), s);
  EXPECT_LT(maxRelDiff(back, x), 1e-4);
}

// ---------------------------------------------------------------------------------------------
// geomr inpaint

TEST(InpaintCli, FillsAFileAndReportsBadInputClearly) {
  test::TempDir dir;
  const cv::Mat pano = syntheticPanorama(256);
  cv::Mat bgr;
  cv::cvtColor(pano, bgr, cv::COLOR_RGB2BGR);
  ASSERT_TRUE(cv::imwrite(dir / "pano.hdr", bgr));
  ASSERT_TRUE(cv::imwrite(dir / "mask.png", holeMask(pano.size())));
  ASSERT_TRUE(cv::imwrite(dir / "small.png", cv::Mat(64, 128, CV_8UC1, cv::Scalar(255))));

  for (const char* method : {"nn", "pullpush"}) {
    const auto ok = test::runCli({"inpaint", dir / "pano.hdr", "--mask", dir / "mask.png", "--out",
                                  dir / (std::string(method) + ".exr"), "--method", method,
                                  "--model", modelPath(), "--quiet"});
    EXPECT_EQ(ok.exitCode, 0) << method << ": " << ok.err;
  }
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  const cv::Mat out = cv::imread(dir / "nn.exr", cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  ASSERT_EQ(out.size(), pano.size());
  EXPECT_TRUE(cv::checkRange(out));

  const auto mismatch = test::runCli(
      {"inpaint", dir / "pano.hdr", "--mask", dir / "small.png", "--out", dir / "x.exr"});
  EXPECT_EQ(mismatch.exitCode, 1);
  EXPECT_NE(mismatch.err.find("geomr: error: mask"), std::string::npos) << mismatch.err;
  EXPECT_NE(mismatch.err.find("128x64"), std::string::npos) << mismatch.err;

  const auto noModel = test::runCli({"inpaint", dir / "pano.hdr", "--mask", dir / "mask.png",
                                     "--out", dir / "x.exr", "--model", dir / "none.onnx"});
  EXPECT_EQ(noModel.exitCode, 1);
  EXPECT_NE(noModel.err.find("none.onnx"), std::string::npos) << noModel.err;

  const auto badExt = test::runCli({"inpaint", dir / "pano.hdr", "--mask", dir / "mask.png",
                                    "--out", dir / "x.tif", "--method", "pullpush"});
  EXPECT_EQ(badExt.exitCode, 1);
  EXPECT_NE(badExt.err.find("unknown extension"), std::string::npos) << badExt.err;

  // A mask file without a known pixel leaves pull-push nothing to spread: named in the error.
  ASSERT_TRUE(cv::imwrite(dir / "holes.png", cv::Mat(pano.size(), CV_8UC1, cv::Scalar(0))));
  const auto allHoles = test::runCli({"inpaint", dir / "pano.hdr", "--mask", dir / "holes.png",
                                      "--out", dir / "x.exr", "--method", "pullpush"});
  EXPECT_EQ(allHoles.exitCode, 1);
  EXPECT_NE(allHoles.err.find("holes.png"), std::string::npos) << allHoles.err;
}

TEST(InpaintCli, MaskHeaderBeyondOpenCVsLimitsIsAnInputError) {
  // OpenCV throws cv::Exception for an image header above 2^30 pixels; readMask() let it escape
  // as an internal error. A 23-byte PGM mask claiming 60000 x 60000 pixels (also a seed of
  // fuzz/fuzz_mask).
  test::TempDir dir;
  cv::Mat bgr;
  cv::cvtColor(syntheticPanorama(64), bgr, cv::COLOR_RGB2BGR);
  ASSERT_TRUE(cv::imwrite(dir / "pano.hdr", bgr));
  test::writeText(dir / "big.pgm", "P5\n60000 60000\n65535\n\x01\x02");
  const auto r = test::runCli({"inpaint", dir / "pano.hdr", "--mask", dir / "big.pgm", "--out",
                               dir / "x.exr", "--method", "pullpush"});
  EXPECT_EQ(r.exitCode, 1) << r.err;
  EXPECT_NE(r.err.find("mask '" + (dir / "big.pgm") + "' cannot be decoded (OpenCV: "),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.exr"));
}

}  // namespace
}  // namespace geomr
