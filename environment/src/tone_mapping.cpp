#include "geomr/environment/tone_mapping.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

void ReinhardCurve::validate() const {
  if (!(std::isfinite(exposure) && exposure > 0.0f && std::isfinite(white) && white > 0.0f)) {
    throw PreconditionError("ReinhardCurve: exposure " + std::to_string(exposure) + " and white " +
                            std::to_string(white) + " must be finite and > 0");
  }
}

float ReinhardCurve::toDisplay(float radiance) const {
  const float x = std::clamp(exposure * radiance, 0.0f, white);
  return x * (1.0f + 1.0f / white) / (1.0f + x);
}

float ReinhardCurve::toRadiance(float display) const {
  const float c = std::clamp(display, 0.0f, 1.0f);
  return c / (1.0f + 1.0f / white - c) / exposure;
}

cv::Mat srgb8ToRadiance(const cv::Mat& rgb8, const ReinhardCurve& curve) {
  curve.validate();
  requireImage(rgb8, CV_8UC3, "srgb8ToRadiance", "the camera image");
  float table[256];
  for (int i = 0; i < 256; ++i) table[i] = curve.toRadiance(srgbToLinear(i / 255.0f));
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

cv::Mat radianceToSrgbFloat(const cv::Mat& linear, const ReinhardCurve& curve) {
  curve.validate();
  if (linear.empty() || linear.depth() != CV_32F) {
    throw PreconditionError(
        "radianceToSrgbFloat: the radiance must be CV_32F (any channel count), "
        "got " +
        describeImage(linear));
  }
  cv::Mat out(linear.size(), linear.type());
  const int n = linear.cols * linear.channels();
  cv::parallel_for_(cv::Range(0, linear.rows), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const float* src = linear.ptr<float>(y);
      float* dst = out.ptr<float>(y);
      for (int i = 0; i < n; ++i) {
        dst[i] = linearToSrgb(curve.toDisplay(std::isfinite(src[i]) ? src[i] : 0.0f));
      }
    }
  });
  return out;
}

cv::Mat radianceToSrgb8(const cv::Mat& linear, const ReinhardCurve& curve) {
  cv::Mat out;
  radianceToSrgbFloat(linear, curve).convertTo(out, CV_8U, 255.0);
  return out;
}

}  // namespace geomr
