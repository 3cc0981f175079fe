#include "geomr/lighting/camera_response.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

/// srgb+knee's display clamp: a saturated 8-bit pixel maps to a finite radiance.
constexpr float kKneeDisplayMax = 1.0f - 0.5f / 255.0f;

}  // namespace

void CameraResponse::validate() const {
  if (!(std::isfinite(exposure) && exposure > 0.0f && std::isfinite(white) && white > 0.0f &&
        knee > 0.0f && knee < 1.0f)) {
    throw PreconditionError("CameraResponse: exposure " + std::to_string(exposure) + " and white " +
                            std::to_string(white) + " must be finite and > 0, knee " +
                            std::to_string(knee) + " in (0, 1)");
  }
}

float CameraResponse::toDisplay(float radiance) const {
  const float x = std::max(exposure * radiance, 0.0f);
  switch (curve) {
    case Curve::Srgb:
      return std::min(x, 1.0f);
    case Curve::SrgbKnee: {
      if (x <= knee) return x;
      const float s = 1.0f - knee;
      return knee + s * (1.0f - std::exp(-(x - knee) / s));
    }
    default: {
      const float xc = std::min(x, white);
      return xc * (1.0f + 1.0f / white) / (1.0f + xc);
    }
  }
}

float CameraResponse::toRadiance(float display) const {
  const float c = std::clamp(display, 0.0f, 1.0f);
  switch (curve) {
    case Curve::Srgb:
      return c / exposure;
    case Curve::SrgbKnee: {
      const float y = std::min(c, kKneeDisplayMax);
      if (y <= knee) return y / exposure;
      const float s = 1.0f - knee;
      return (knee - s * std::log(1.0f - (y - knee) / s)) / exposure;
    }
    default:
      return c / (1.0f + 1.0f / white - c) / exposure;
  }
}

cv::Vec3f CameraResponse::pixelRadiance(const cv::Vec3b& srgb) const {
  return {toRadiance(srgbToLinear(srgb[0] / 255.0f)), toRadiance(srgbToLinear(srgb[1] / 255.0f)),
          toRadiance(srgbToLinear(srgb[2] / 255.0f))};
}

const char* toString(CameraResponse::Curve curve) {
  switch (curve) {
    case CameraResponse::Curve::Srgb:
      return "srgb";
    case CameraResponse::Curve::SrgbKnee:
      return "srgb+knee";
    default:
      return "reinhard";
  }
}

std::optional<CameraResponse::Curve> parseResponseCurve(const std::string& name) {
  for (const auto c : {CameraResponse::Curve::Srgb, CameraResponse::Curve::SrgbKnee,
                       CameraResponse::Curve::Reinhard}) {
    if (name == toString(c)) return c;
  }
  return std::nullopt;
}

cv::Mat srgb8ToRadiance(const cv::Mat& rgb8, const CameraResponse& response) {
  response.validate();
  requireImage(rgb8, CV_8UC3, "srgb8ToRadiance", "the camera image");
  float table[256];
  for (int i = 0; i < 256; ++i) table[i] = response.toRadiance(srgbToLinear(i / 255.0f));
  cv::Mat out(rgb8.size(), CV_32FC3);
  cv::parallel_for_(cv::Range(0, rgb8.rows), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const uchar* src = rgb8.ptr<uchar>(y);
      float* dst = out.ptr<float>(y);
      for (int i = 0; i < 3 * rgb8.cols; ++i) dst[i] = table[src[i]];
    }
  });
  return out;
}

cv::Mat radianceToSrgbFloat(const cv::Mat& linear, const CameraResponse& response) {
  response.validate();
  if (linear.empty() || linear.depth() != CV_32F) {
    throw PreconditionError(
        "radianceToSrgbFloat: the radiance must be CV_32F (any channel count), got " +
        describeImage(linear));
  }
  cv::Mat out(linear.size(), linear.type());
  const int n = linear.cols * linear.channels();
  cv::parallel_for_(cv::Range(0, linear.rows), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const float* src = linear.ptr<float>(y);
      float* dst = out.ptr<float>(y);
      for (int i = 0; i < n; ++i) {
        dst[i] = linearToSrgb(response.toDisplay(std::isfinite(src[i]) ? src[i] : 0.0f));
      }
    }
  });
  return out;
}

cv::Mat radianceToSrgb8(const cv::Mat& linear, const CameraResponse& response) {
  cv::Mat out;
  radianceToSrgbFloat(linear, response).convertTo(out, CV_8U, 255.0);
  return out;
}

}  // namespace geomr
