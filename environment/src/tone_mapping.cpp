#include "geomr/environment/tone_mapping.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"

namespace geomr {

void ToneCurve::validate() const {
  if (!(std::isfinite(exposure) && exposure > 0.0f && std::isfinite(white) && white > 0.0f)) {
    throw PreconditionError("ToneCurve: exposure " + std::to_string(exposure) + " and white " +
                            std::to_string(white) + " must be finite and > 0");
  }
}

float ToneCurve::forward(float radiance) const {
  const float x = std::clamp(exposure * radiance, 0.0f, white);
  return x * (1.0f + 1.0f / white) / (1.0f + x);
}

float ToneCurve::inverse(float display) const {
  const float c = std::clamp(display, 0.0f, 1.0f);
  return c / (1.0f + 1.0f / white - c) / exposure;
}

cv::Mat inverseToneMap(const cv::Mat& rgb8, const ToneCurve& curve) {
  curve.validate();
  if (rgb8.type() != CV_8UC3) throw PreconditionError("inverseToneMap: expected CV_8UC3");
  float table[256];
  for (int i = 0; i < 256; ++i) table[i] = curve.inverse(srgbToLinear(i / 255.0f));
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

cv::Mat toneMapFloat(const cv::Mat& linear, const ToneCurve& curve) {
  curve.validate();
  if (linear.depth() != CV_32F) throw PreconditionError("toneMapFloat: expected CV_32F");
  cv::Mat out(linear.size(), linear.type());
  const int n = linear.cols * linear.channels();
  cv::parallel_for_(cv::Range(0, linear.rows), [&](const cv::Range& r) {
    for (int y = r.start; y < r.end; ++y) {
      const float* src = linear.ptr<float>(y);
      float* dst = out.ptr<float>(y);
      for (int i = 0; i < n; ++i) {
        dst[i] = linearToSrgb(curve.forward(std::isfinite(src[i]) ? src[i] : 0.0f));
      }
    }
  });
  return out;
}

cv::Mat toneMap(const cv::Mat& linear, const ToneCurve& curve) {
  cv::Mat out;
  toneMapFloat(linear, curve).convertTo(out, CV_8U, 255.0);
  return out;
}

}  // namespace geomr
