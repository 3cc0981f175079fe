#pragma once
// The bilinear tap of the CPU environment methods (stitching's image fetch, the LUT's prepared
// taps): one implementation, so both stay in bounds on any coordinate.

#include <algorithm>

namespace geomr {

/// Bilinear tap at continuous pixel coordinates (u, v) (pixel centres at integers) into a w x h
/// image (w, h >= 1), border replicated: the value is (1 - wy) ((1 - wx) I(x0, y0) + wx I(x1, y0))
/// + wy ((1 - wx) I(x0, y1) + wx I(x1, y1)), every index inside the image. x0 <= w - 2 when w >= 2
/// (so x1 = x0 + 1 there, as a prepared offset assumes), likewise y0.
struct BilinearTap {
  int x0, y0, x1, y1;
  float wx, wy;
};

/// A NaN coordinate lands on pixel 0 and +-inf on the border: std::clamp passes NaN through, and
/// converting NaN (or anything outside int's range) to int is undefined behaviour.
inline BilinearTap bilinearTap(float u, float v, int w, int h) {
  u = u > 0.0f ? std::min(u, w - 1.0f) : 0.0f;  // false for NaN
  v = v > 0.0f ? std::min(v, h - 1.0f) : 0.0f;
  const int x0 = std::min(static_cast<int>(u), std::max(w - 2, 0));
  const int y0 = std::min(static_cast<int>(v), std::max(h - 2, 0));
  return {x0, y0, std::min(x0 + 1, w - 1), std::min(y0 + 1, h - 1), u - x0, v - y0};
}

}  // namespace geomr
