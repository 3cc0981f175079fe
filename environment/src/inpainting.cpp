#include "geomr/environment/inpainting.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/environment/pull_push.hpp"

namespace geomr {

namespace {

constexpr float kFallbackGeoMean = 0.18f;

/// The inputs of Inpainter::complete and completePullPush (`who`).
void requirePanoramaAndMask(const cv::Mat& panorama, const cv::Mat& knownMask, const char* who) {
  requireImage(panorama, CV_32FC3, who, "the panorama (linear RGB)");
  if (panorama.cols != 2 * panorama.rows || panorama.rows < 4) {
    throw PreconditionError(std::string(who) + ": the panorama is " + describeImage(panorama) +
                            ": an equirectangular panorama must be twice as wide as high (W = 2H, "
                            "H >= 4)");
  }
  requireImage(knownMask, CV_8UC1, panorama.size(), who, "the known mask (255 = known)");
}

cv::Mat knownAsFloat(const cv::Mat& known) {
  cv::Mat k;
  known.convertTo(k, CV_32F);
  cv::threshold(k, k, 0.0, 1.0, cv::THRESH_BINARY);
  return k;
}

/// Bilinear resampling of a panorama to `size`, pixel centres aligned (docs/design.md section 1),
/// wrapping horizontally and clamping at the poles.
cv::Mat resamplePanorama(const cv::Mat& src, cv::Size size) {
  cv::Mat padded;
  cv::copyMakeBorder(src, padded, 0, 0, 1, 1, cv::BORDER_WRAP);
  cv::copyMakeBorder(padded, padded, 1, 1, 0, 0, cv::BORDER_REPLICATE);
  cv::Mat mapX(size, CV_32FC1), mapY(size, CV_32FC1);
  const float sx = static_cast<float>(src.cols) / size.width;
  const float sy = static_cast<float>(src.rows) / size.height;
  for (int x = 0; x < size.width; ++x) mapX.at<float>(0, x) = (x + 0.5f) * sx - 0.5f + 1.f;
  for (int y = 1; y < size.height; ++y) mapX.row(0).copyTo(mapX.row(y));
  for (int y = 0; y < size.height; ++y) mapY.row(y).setTo((y + 0.5f) * sy - 0.5f + 1.f);
  cv::Mat out;
  cv::remap(padded, out, mapX, mapY, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

/// Mean of the known pixels over each network pixel (area weights), and the known share.
void downsampleKnown(const cv::Mat& tone, const cv::Mat& knownF, cv::Mat& toneSmall,
                     cv::Mat& shareSmall) {
  const cv::Size net(kNetworkWidth, kNetworkHeight);
  cv::Mat premult;
  cv::Mat known3;
  cv::merge(std::vector<cv::Mat>{knownF, knownF, knownF}, known3);
  cv::multiply(tone, known3, premult);
  const int interp = tone.cols >= kNetworkWidth ? cv::INTER_AREA : cv::INTER_LINEAR;
  cv::Mat sumSmall;
  if (tone.size() == net) {
    sumSmall = premult;
    shareSmall = knownF.clone();
  } else {
    cv::resize(premult, sumSmall, net, 0, 0, interp);
    cv::resize(knownF, shareSmall, net, 0, 0, interp);
  }
  toneSmall.create(net, CV_32FC3);
  for (int y = 0; y < net.height; ++y) {
    for (int x = 0; x < net.width; ++x) {
      const float w = shareSmall.at<float>(y, x);
      const cv::Vec3f s = sumSmall.at<cv::Vec3f>(y, x);
      toneSmall.at<cv::Vec3f>(y, x) = w > 1e-6f ? s / w : cv::Vec3f(0, 0, 0);
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// ToneMapping

float ToneMapping::exposureScale(const cv::Mat& panorama, const cv::Mat& known) {
  double sumLog = 0.0;
  std::size_t n = 0;
  for (int y = 0; y < panorama.rows; ++y) {
    const cv::Vec3f* p = panorama.ptr<cv::Vec3f>(y);
    const unsigned char* k = known.ptr<unsigned char>(y);
    for (int x = 0; x < panorama.cols; ++x) {
      if (!k[x]) continue;
      const float l = luminance709(p[x]);
      if (!std::isfinite(l)) continue;
      sumLog += std::log(std::max(l, kLuminanceFloor));
      ++n;
    }
  }
  const double geoMean = n ? std::exp(sumLog / static_cast<double>(n)) : kFallbackGeoMean;
  return static_cast<float>(kExposureTarget / geoMean);
}

cv::Mat ToneMapping::toTone(const cv::Mat& x, float scale) {
  cv::Mat t(x.size(), CV_32FC3);
  const float inv = 1.f / std::log1p(kToneRange);
  for (int y = 0; y < x.rows; ++y) {
    const float* src = x.ptr<float>(y);
    float* dst = t.ptr<float>(y);
    for (int i = 0; i < 3 * x.cols; ++i) {
      const float v = src[i];
      // NaN fails v > 0 and maps to 0 with the negatives.
      dst[i] = v > 0.f ? std::min(1.f, std::log1p(scale * v) * inv) : 0.f;
    }
  }
  return t;
}

cv::Mat ToneMapping::fromTone(const cv::Mat& t, float scale) {
  cv::Mat x(t.size(), CV_32FC3);
  const float range = std::log1p(kToneRange);
  for (int y = 0; y < t.rows; ++y) {
    const float* src = t.ptr<float>(y);
    float* dst = x.ptr<float>(y);
    for (int i = 0; i < 3 * t.cols; ++i) {
      dst[i] = std::expm1(std::clamp(src[i], 0.f, 1.f) * range) / scale;
    }
  }
  return x;
}

// ---------------------------------------------------------------------------------------------
// Options and the network input

void InpaintOptions::validate() const {
  if (!(knownShareThreshold > 0.f && knownShareThreshold <= 1.f)) {
    throw PreconditionError("InpaintOptions::knownShareThreshold must be in (0, 1], got " +
                            std::to_string(knownShareThreshold));
  }
}

cv::Mat packNetworkInput(const cv::Mat& tone, const cv::Mat& known) {
  const cv::Size net(kNetworkWidth, kNetworkHeight);
  requireImage(tone, CV_32FC3, net, "packNetworkInput", "the tone image");
  requireImage(known, CV_8UC1, net, "packNetworkInput", "the known mask");
  const int shape[] = {1, 4, kNetworkHeight, kNetworkWidth};
  cv::Mat blob(4, shape, CV_32F);
  const int plane = kNetworkWidth * kNetworkHeight;
  float* b = blob.ptr<float>();
  for (int y = 0; y < kNetworkHeight; ++y) {
    for (int x = 0; x < kNetworkWidth; ++x) {
      const int i = y * kNetworkWidth + x;
      const cv::Vec3f t = tone.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) b[c * plane + i] = 2.f * t[c] - 1.f;
      b[3 * plane + i] = known.at<unsigned char>(y, x) ? 1.f : 0.f;
    }
  }
  return blob;
}

// ---------------------------------------------------------------------------------------------
// Inpainter

struct Inpainter::Impl {
  cv::dnn::Net net;
  InpaintOptions options;
};

Inpainter::Inpainter(const std::string& modelPath, InpaintOptions options)
    : mImpl(std::make_unique<Impl>()) {
  options.validate();
  mImpl->options = options;
  if (modelPath.empty()) throw InputError("no inpainting model given (an .onnx file)");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(modelPath, ec)) {
    throw InputError("inpainting model '" + modelPath + "' does not exist or is not a file");
  }
  try {
    mImpl->net = cv::dnn::readNetFromONNX(modelPath);
  } catch (const cv::Exception& e) {
    throw InputError("inpainting model '" + modelPath + "' cannot be loaded as ONNX: " + e.what());
  }
  if (mImpl->net.empty()) {
    throw InputError("inpainting model '" + modelPath + "' holds no network");
  }
  mImpl->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  mImpl->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  // One trial run checks the input and output shapes once, here, rather than on first use.
  const int shape[] = {1, 4, kNetworkHeight, kNetworkWidth};
  cv::Mat probe(4, shape, CV_32F, cv::Scalar(0));
  cv::Mat out;
  try {
    out = forward(probe);
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw InputError("inpainting model '" + modelPath +
                     "' does not take a 1x4x128x256 input: " + e.what());
  }
}

Inpainter::~Inpainter() = default;
Inpainter::Inpainter(Inpainter&&) noexcept = default;
Inpainter& Inpainter::operator=(Inpainter&&) noexcept = default;

const InpaintOptions& Inpainter::options() const { return mImpl->options; }

cv::Mat Inpainter::forward(const cv::Mat& input) {
  if (input.dims != 4 || input.size[0] != 1 || input.size[1] != 4 ||
      input.size[2] != kNetworkHeight || input.size[3] != kNetworkWidth || input.type() != CV_32F) {
    throw PreconditionError("Inpainter::forward: input must be a CV_32F blob 1x4x128x256");
  }
  mImpl->net.setInput(input);
  cv::Mat out = mImpl->net.forward();
  if (out.dims != 4 || out.size[0] != 1 || out.size[1] != 3 || out.size[2] != kNetworkHeight ||
      out.size[3] != kNetworkWidth) {
    throw InputError("inpainting model gives an output that is not 1x3x128x256");
  }
  return out.clone();
}

cv::Mat Inpainter::complete(const cv::Mat& panorama, const cv::Mat& knownMask) {
  requirePanoramaAndMask(panorama, knownMask, "Inpainter::complete");
  const int knownCount = cv::countNonZero(knownMask);
  if (knownCount == static_cast<int>(knownMask.total())) return panorama.clone();
  const InpaintOptions& o = mImpl->options;

  const float scale = ToneMapping::exposureScale(panorama, knownMask);
  const cv::Mat knownF = knownAsFloat(knownMask);
  const cv::Mat tone = ToneMapping::toTone(panorama, scale);  // holes read as anything: masked
  cv::Mat toneSmall, shareSmall;
  downsampleKnown(tone, knownF, toneSmall, shareSmall);
  const cv::Mat knownSmall = shareSmall >= o.knownShareThreshold;

  // The baseline the network corrects: pull-push in the tone domain, at the network size (its
  // input) and at full resolution (what the correction is added to). With no known pixel both are
  // the tone of the fallback exposure's mid-grey (also at the network size when the known pixels
  // are too sparse to count there).
  const float grey = std::log1p(ToneMapping::kExposureTarget) / std::log1p(ToneMapping::kToneRange);
  const cv::Mat baseSmall = cv::countNonZero(knownSmall) > 0
                                ? pullPushFill(toneSmall, knownSmall)
                                : cv::Mat(toneSmall.size(), CV_32FC3, cv::Scalar::all(grey));
  const cv::Mat baseFull = knownCount > 0
                               ? pullPushFill(tone, knownMask)
                               : cv::Mat(panorama.size(), CV_32FC3, cv::Scalar::all(grey));

  // The network sees the pull-push fill (known pixels are their own value) and the mask.
  const cv::Mat out = forward(packNetworkInput(baseSmall, knownSmall));
  const int plane = kNetworkWidth * kNetworkHeight;
  // The network's correction of the pull-push fill, in tone units, upsampled onto the full
  // resolution fill: at full resolution the fill meets the known pixels exactly, so no seam.
  cv::Mat correction(kNetworkHeight, kNetworkWidth, CV_32FC3);
  const float* r = out.ptr<float>();
  for (int y = 0; y < kNetworkHeight; ++y) {
    for (int x = 0; x < kNetworkWidth; ++x) {
      const int i = y * kNetworkWidth + x;
      const cv::Vec3f t = baseSmall.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        correction.at<cv::Vec3f>(y, x)[c] =
            std::clamp(0.5f * (r[c * plane + i] + 1.f), 0.f, 1.f) - t[c];
      }
    }
  }
  cv::Mat fill = baseFull + resamplePanorama(correction, panorama.size());
  cv::Mat result = ToneMapping::fromTone(fill, scale);  // clamps the tone to [0, 1]
  panorama.copyTo(result, knownMask);
  return result;
}

// ---------------------------------------------------------------------------------------------
// Pull-push baseline and helpers

cv::Mat completePullPush(const cv::Mat& panorama, const cv::Mat& knownMask) {
  requirePanoramaAndMask(panorama, knownMask, "completePullPush");
  const int knownCount = cv::countNonZero(knownMask);
  if (knownCount == static_cast<int>(knownMask.total())) return panorama.clone();
  if (knownCount == 0) {
    throw PreconditionError(
        "completePullPush: pull-push needs at least one known pixel; the mask is all holes");
  }
  const float scale = ToneMapping::exposureScale(panorama, knownMask);
  const cv::Mat filled = pullPushFill(ToneMapping::toTone(panorama, scale), knownMask);
  cv::Mat result = ToneMapping::fromTone(filled, scale);
  panorama.copyTo(result, knownMask);
  return result;
}

void writePanorama(const std::string& path, const cv::Mat& panorama) {
  requireImage(panorama, CV_32FC3, "writePanorama", "the panorama (linear RGB)");
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext == ".hdr" || ext == ".exr") {
    writeImageAtomic(path, panorama, true);
    return;
  }
  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg") {
    throw InputError("output '" + path + "': unknown extension (use .hdr, .exr, .png or .jpg)");
  }
  cv::Mat all(panorama.size(), CV_8UC1, cv::Scalar(255));
  const float geoMean = ToneMapping::kExposureTarget / ToneMapping::exposureScale(panorama, all);
  const float exposure = 0.18f / geoMean;
  cv::Mat out(panorama.size(), CV_8UC3);
  for (int y = 0; y < panorama.rows; ++y) {
    const float* p = panorama.ptr<float>(y);
    unsigned char* q = out.ptr<unsigned char>(y);
    for (int i = 0; i < 3 * panorama.cols; ++i) {
      float v = std::isfinite(p[i]) ? std::max(0.f, p[i] * exposure) : 0.f;
      q[i] = cv::saturate_cast<unsigned char>(linearToSrgb(v / (1.f + v)) * 255.f + 0.5f);
    }
  }
  writeImageAtomic(path, out, true);
}

}  // namespace geomr
