#include "geomr/conditioning/hole_filling.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

void HoleFillingOptions::validate() const {
  if (maxHoleArea < 1 || radius < 1 || !(colorSigma > 0.0f) || !(jumpBase > 0.0f) ||
      !(jumpPerMetre >= 0.0f)) {
    throw PreconditionError("HoleFillingOptions: maxHoleArea " + std::to_string(maxHoleArea) +
                            ", radius " + std::to_string(radius) + ", colorSigma " +
                            std::to_string(colorSigma) + ", jumpBase " + std::to_string(jumpBase) +
                            " (expected >= 1, >= 1, > 0, > 0)");
  }
}

namespace {

struct Candidate {
  float z;
  float w;
  float dx, dy;  ///< offset from the pixel being filled
};

/// Depth at the window centre from the candidates with lo <= z <= hi: inverse depth is affine in
/// pixel coordinates on a plane, so a weighted least-squares fit of 1/z = a + b dx + c dy is
/// exact on tilted planar surfaces, where a weighted mean is biased towards the nearer side.
/// Falls back to the weighted mean where the fit is ill-posed, and stays inside [lo, hi] so the
/// value never leaves its layer.
float layerDepthAtCentre(const std::vector<Candidate>& c, float lo, float hi) {
  double s = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0, sw = 0, swx = 0, swy = 0, sz = 0;
  for (const Candidate& k : c) {
    if (k.z < lo || k.z > hi) continue;
    const double w = k.w, inv = 1.0 / k.z;
    s += w;
    sx += w * k.dx;
    sy += w * k.dy;
    sxx += w * k.dx * k.dx;
    sxy += w * k.dx * k.dy;
    syy += w * k.dy * k.dy;
    sw += w * inv;
    swx += w * inv * k.dx;
    swy += w * inv * k.dy;
    sz += w * k.z;
  }
  const float mean = static_cast<float>(sz / s);
  // Normal equations of [1 dx dy] (a b c)^T = 1/z; solved by Cramer's rule for a only.
  const double det =
      s * (sxx * syy - sxy * sxy) - sx * (sx * syy - sxy * sy) + sy * (sx * sxy - sxx * sy);
  if (!(std::abs(det) > 1e-9 * s * s * s)) return mean;
  const double a =
      (sw * (sxx * syy - sxy * sxy) - sx * (swx * syy - sxy * swy) + sy * (swx * sxy - sxx * swy)) /
      det;
  if (!(a > 0.0)) return mean;
  return std::clamp(static_cast<float>(1.0 / a), lo, hi);
}

/// Depth of the heaviest depth layer among the candidates `c`, at the window centre.
///
/// Layers are found in a histogram of depth with bins half the jump threshold at the window's
/// nearest depth, split at empty bins: two depths more than a threshold apart always have an
/// empty bin between them, so no layer holds a gap larger than the jump threshold (a layer may be
/// split more finely than necessary, which never mixes surfaces). O(n + bins), no sort.
float heaviestLayerDepth(const std::vector<Candidate>& c, float jumpBase, float jumpPerMetre) {
  float lo = c[0].z, hi = c[0].z;
  for (const Candidate& k : c) {
    lo = std::min(lo, k.z);
    hi = std::max(hi, k.z);
  }
  // Most windows hold one surface.
  if (hi - lo <= jumpBase + jumpPerMetre * lo) return layerDepthAtCentre(c, lo, hi);
  constexpr int kMaxBins = 1024;
  const float binWidth = 0.5f * (jumpBase + jumpPerMetre * lo);
  const int bins = std::min(kMaxBins, static_cast<int>((hi - lo) / binWidth) + 1);
  std::array<float, kMaxBins> weight;  // only the bins in use are cleared (4 KiB otherwise)
  std::fill_n(weight.begin(), bins, 0.0f);
  for (const Candidate& k : c) {
    // Depths past the last bin (a window spanning > 1024 half-thresholds) share it: still
    // separated from nearer layers by the empty bins before it.
    const int b = std::min(bins - 1, static_cast<int>((k.z - lo) / binWidth));
    weight[b] += k.w;
  }
  float bestWeight = -1.0f, layerWeight = 0.0f;
  int first = 0, bestFirst = 0, bestLast = 0;
  for (int b = 0; b <= bins; ++b) {
    if (b < bins && weight[b] > 0.0f) {
      if (layerWeight == 0.0f) first = b;
      layerWeight += weight[b];
    } else if (layerWeight > 0.0f) {
      if (layerWeight > bestWeight) {
        bestWeight = layerWeight;
        bestFirst = first;
        bestLast = b - 1;
      }
      layerWeight = 0.0f;
    }
  }
  // The layer's depth range: its bins' bounds (the last bin also holds everything beyond it).
  const float layerLo = lo + bestFirst * binWidth;
  const float layerHi = bestLast == bins - 1 ? hi : lo + (bestLast + 1) * binWidth;
  return layerDepthAtCentre(c, layerLo, layerHi);
}

}  // namespace

int fillDepthHoles(cv::Mat& depth, cv::Mat& label, const cv::Mat& colorRgb,
                   const HoleFillingOptions& options) {
  options.validate();
  requireImage(depth, CV_32FC1, "hole filling", "the depth (metres)");
  requireImage(label, CV_8UC1, depth.size(), "hole filling", "the label (of the depth's size)");
  requireOptionalImage(colorRgb, CV_8UC3, depth.size(), "hole filling",
                       "the colour (of the depth's size: map depth to colour first)");
  const bool useColor = !colorRgb.empty();

  // Holes are invalid pixels inside the field of view; non-finite depth counts as invalid. Only
  // hole pixels are visited (a frame is mostly valid), with scratch buffers kept per thread so
  // that a call costs no page faults.
  const int width = depth.cols, height = depth.rows;
  auto isValid = [&](int u, int v) {
    const float z = depth.ptr<float>(v)[u];
    return z > 0.0f && std::isfinite(z);
  };
  auto isHole = [&](int u, int v) {
    return !isValid(u, v) && label.ptr<uchar>(v)[u] != kDepthOutside;
  };
  thread_local std::vector<uchar> visited;
  thread_local std::vector<cv::Point> component, ring, nextRing;
  visited.assign(static_cast<std::size_t>(width) * height, 0);
  auto forNeighbours = [&](cv::Point p, auto&& f) {
    if (p.x > 0) f(cv::Point(p.x - 1, p.y));
    if (p.x + 1 < width) f(cv::Point(p.x + 1, p.y));
    if (p.y > 0) f(cv::Point(p.x, p.y - 1));
    if (p.y + 1 < height) f(cv::Point(p.x, p.y + 1));
  };
  const int r = options.radius;
  std::vector<float> spatial((2 * r + 1) * (2 * r + 1));
  const float spatialSigma = 0.5f * r + 0.5f;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      spatial[(dy + r) * (2 * r + 1) + dx + r] =
          std::exp(-(dx * dx + dy * dy) / (2.0f * spatialSigma * spatialSigma));
    }
  }
  // exp(-|c - c0|^2 / 2 sigma^2) is the product of one factor per channel: a 256-entry table.
  std::array<float, 256> colorWeight;
  for (int d = 0; d < 256; ++d) {
    colorWeight[d] = std::exp(-(d * d) / (2.0f * options.colorSigma * options.colorSigma));
  }

  int filled = 0;
  std::vector<Candidate> candidates;
  std::vector<float> values;
  auto fillRing = [&](const std::vector<cv::Point>& pixels) {
    values.assign(pixels.size(), 0.0f);
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const cv::Point p = pixels[i];
      candidates.clear();
      const cv::Vec3b c0 = useColor ? colorRgb.at<cv::Vec3b>(p) : cv::Vec3b();
      for (int y = std::max(0, p.y - r); y <= std::min(height - 1, p.y + r); ++y) {
        const float* z = depth.ptr<float>(y);
        for (int x = std::max(0, p.x - r); x <= std::min(width - 1, p.x + r); ++x) {
          if (!(z[x] > 0.0f) || !std::isfinite(z[x])) continue;
          float w = spatial[(y - p.y + r) * (2 * r + 1) + x - p.x + r];
          if (useColor) {
            const cv::Vec3b c = colorRgb.ptr<cv::Vec3b>(y)[x];
            w *= colorWeight[std::abs(c[0] - c0[0])] * colorWeight[std::abs(c[1] - c0[1])] *
                 colorWeight[std::abs(c[2] - c0[2])];
          }
          candidates.push_back({z[x], w + 1e-12f, float(x - p.x), float(y - p.y)});
        }
      }
      if (!candidates.empty()) {
        values[i] = heaviestLayerDepth(candidates, options.jumpBase, options.jumpPerMetre);
      }
    }
    // Written only after the whole ring is computed: the result does not depend on the order
    // within a ring.
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      if (values[i] > 0.0f) {
        depth.at<float>(pixels[i]) = values[i];
        label.at<uchar>(pixels[i]) = kDepthFilled;
        ++filled;
      }
    }
  };

  for (int v0 = 0; v0 < height; ++v0) {
    for (int u0 = 0; u0 < width; ++u0) {
      const std::size_t i0 = static_cast<std::size_t>(v0) * width + u0;
      if (visited[i0] || !isHole(u0, v0)) continue;
      // The 4-connected hole component (flood fill), and its border ring: hole pixels next to a
      // valid pixel.
      component.clear();
      ring.clear();
      component.emplace_back(u0, v0);
      visited[i0] = 1;
      for (std::size_t k = 0; k < component.size(); ++k) {
        bool border = false;
        forNeighbours(component[k], [&](cv::Point q) {
          uchar& seen = visited[static_cast<std::size_t>(q.y) * width + q.x];
          if (isValid(q.x, q.y)) {
            border = true;
          } else if (!seen && isHole(q.x, q.y)) {
            seen = 1;
            component.push_back(q);
          }
        });
        if (border) ring.push_back(component[k]);
      }
      if (static_cast<int>(component.size()) > options.maxHoleArea) continue;
      // Peel the hole ring by ring (geodesic L1 distance to the valid border), border first. A
      // hole bordered only by pixels outside the field of view has no ring and stays a hole.
      for (const cv::Point p : ring) visited[static_cast<std::size_t>(p.y) * width + p.x] = 2;
      while (!ring.empty()) {
        fillRing(ring);
        nextRing.clear();
        for (const cv::Point p : ring) {
          forNeighbours(p, [&](cv::Point q) {
            uchar& state = visited[static_cast<std::size_t>(q.y) * width + q.x];
            if (state == 1 && !isValid(q.x, q.y)) {
              state = 2;
              nextRing.push_back(q);
            }
          });
        }
        std::swap(ring, nextRing);
      }
    }
  }
  return filled;
}

}  // namespace geomr
