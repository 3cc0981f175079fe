#include "geomr/environment/pull_push.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

/// One pyramid level: premultiplied-free colour (n channels, interleaved) and weight.
struct Level {
  int width = 0;
  int height = 0;
  std::vector<float> color;   // width * height * channels
  std::vector<float> weight;  // width * height
};

Level pull(const Level& fine, int channels) {
  Level c;
  c.width = (fine.width + 1) / 2;
  c.height = (fine.height + 1) / 2;
  c.color.assign(static_cast<std::size_t>(c.width) * c.height * channels, 0.f);
  c.weight.assign(static_cast<std::size_t>(c.width) * c.height, 0.f);
  std::vector<float> acc(channels);
  for (int y = 0; y < c.height; ++y) {
    for (int x = 0; x < c.width; ++x) {
      float wsum = 0.f;
      std::fill(acc.begin(), acc.end(), 0.f);
      for (int dy = 0; dy < 2; ++dy) {
        const int fy = 2 * y + dy;
        if (fy >= fine.height) continue;
        for (int dx = 0; dx < 2; ++dx) {
          const int fx = 2 * x + dx;
          if (fx >= fine.width) continue;
          const std::size_t i = static_cast<std::size_t>(fy) * fine.width + fx;
          const float w = fine.weight[i];
          if (w <= 0.f) continue;
          wsum += w;
          for (int k = 0; k < channels; ++k) acc[k] += w * fine.color[i * channels + k];
        }
      }
      const std::size_t j = static_cast<std::size_t>(y) * c.width + x;
      if (wsum > 0.f) {
        for (int k = 0; k < channels; ++k) c.color[j * channels + k] = acc[k] / wsum;
      }
      c.weight[j] = std::min(1.f, wsum);
    }
  }
  return c;
}

/// fine = w fine + (1 - w) bilinear(coarse), coarse pixel i centred on fine coordinate 2i + 0.5.
void push(Level& fine, const Level& coarse, int channels, bool wrap) {
  std::vector<float> up(channels);
  for (int y = 0; y < fine.height; ++y) {
    const float cy = std::clamp((y - 0.5f) * 0.5f, 0.f, static_cast<float>(coarse.height - 1));
    const int y0 = static_cast<int>(cy);
    const int y1 = std::min(y0 + 1, coarse.height - 1);
    const float ty = cy - y0;
    for (int x = 0; x < fine.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * fine.width + x;
      const float w = fine.weight[i];
      if (w >= 1.f) continue;
      float cx = (x - 0.5f) * 0.5f;
      int x0, x1;
      float tx;
      if (wrap) {
        const float f = std::floor(cx);
        tx = cx - f;
        x0 = ((static_cast<int>(f) % coarse.width) + coarse.width) % coarse.width;
        x1 = (x0 + 1) % coarse.width;
      } else {
        cx = std::clamp(cx, 0.f, static_cast<float>(coarse.width - 1));
        x0 = static_cast<int>(cx);
        x1 = std::min(x0 + 1, coarse.width - 1);
        tx = cx - x0;
      }
      const std::size_t a = (static_cast<std::size_t>(y0) * coarse.width + x0) * channels;
      const std::size_t b = (static_cast<std::size_t>(y0) * coarse.width + x1) * channels;
      const std::size_t c = (static_cast<std::size_t>(y1) * coarse.width + x0) * channels;
      const std::size_t d = (static_cast<std::size_t>(y1) * coarse.width + x1) * channels;
      for (int k = 0; k < channels; ++k) {
        const float top = (1 - tx) * coarse.color[a + k] + tx * coarse.color[b + k];
        const float bottom = (1 - tx) * coarse.color[c + k] + tx * coarse.color[d + k];
        up[k] = (1 - ty) * top + ty * bottom;
      }
      float* out = &fine.color[i * channels];
      for (int k = 0; k < channels; ++k) out[k] = w * out[k] + (1 - w) * up[k];
      // The level is now complete here: its weight no longer gates a finer level's push.
    }
  }
}

}  // namespace

cv::Mat pullPushFill(const cv::Mat& image, const cv::Mat& weights, const PullPushOptions& options) {
  if (image.empty() || image.depth() != CV_32F || image.channels() > 4) {
    throw PreconditionError("pullPushFill: the image must be CV_32FC1..4, got " +
                            describeImage(image));
  }
  if ((weights.type() != CV_32FC1 && weights.type() != CV_8UC1) || weights.size() != image.size()) {
    throw PreconditionError(
        "pullPushFill: the weights must be CV_32FC1 or CV_8UC1 of the image's "
        "size (" +
        describeImage(image) + "), got " + describeImage(weights));
  }
  const int channels = image.channels();
  std::vector<Level> levels(1);
  Level& base = levels[0];  // valid until the first push_back below
  base.width = image.cols;
  base.height = image.rows;
  base.color.assign(static_cast<std::size_t>(image.total()) * channels, 0.f);
  base.weight.assign(image.total(), 0.f);
  bool any = false;
  for (int y = 0; y < image.rows; ++y) {
    const float* src = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      const float w = weights.type() == CV_8UC1 ? (weights.at<unsigned char>(y, x) ? 1.f : 0.f)
                                                : std::clamp(weights.at<float>(y, x), 0.f, 1.f);
      const std::size_t i = static_cast<std::size_t>(y) * image.cols + x;
      base.weight[i] = w;
      if (w > 0.f) {
        any = true;
        for (int k = 0; k < channels; ++k) base.color[i * channels + k] = src[x * channels + k];
      }
    }
  }
  if (!any) throw PreconditionError("pullPushFill: no pixel has a positive weight");

  while (levels.back().width > 1 || levels.back().height > 1) {
    levels.push_back(pull(levels.back(), channels));
  }
  // The coarsest level (1 x 1) holds the weighted mean; its weight is 1 since some input is known.
  levels.back().weight.assign(levels.back().weight.size(), 1.f);
  for (int l = static_cast<int>(levels.size()) - 2; l >= 0; --l) {
    push(levels[l], levels[l + 1], channels, options.wrapHorizontal);
  }

  const Level& filled = levels.front();  // `base` dangles after the pushes into `levels`
  cv::Mat out(image.size(), image.type());
  for (int y = 0; y < image.rows; ++y) {
    float* dst = out.ptr<float>(y);
    const float* src = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * image.cols + x;
      const bool known = filled.weight[i] >= 1.f;
      for (int k = 0; k < channels; ++k) {
        dst[x * channels + k] = known ? src[x * channels + k] : filled.color[i * channels + k];
      }
    }
  }
  return out;
}

}  // namespace geomr
