#include "geomr/conditioning/edge_refinement.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "geomr/conditioning/depth_mapping.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

void EdgeRefinementOptions::validate() const {
  if (radius < 1 || radius > 32 || maxGap < 0 || maxGap > 32 || !(minGradient > 0.0f) ||
      !std::isfinite(minGradient)) {
    throw PreconditionError("EdgeRefinementOptions: radius " + std::to_string(radius) +
                            ", maxGap " + std::to_string(maxGap) + ", minGradient " +
                            std::to_string(minGradient) +
                            " (expected radius in [1, 32], maxGap in [0, 32], minGradient > 0)");
  }
}

namespace {

/// Two valid depths (metres) on either side of an occluding jump of the edge-alignment measure.
bool isDiscontinuity(float z1, float z2) {
  return isOccludingJump(z1, z2) || isOccludingJump(z2, z1);
}

/// One row or one column of the images, as element strides between successive pixels along it
/// (`greyAcross`: to the same pixel of the neighbouring line).
struct Line {
  float* z;
  unsigned char* label;
  const unsigned char* grey;
  std::ptrdiff_t zStep, labelStep, greyStep, greyAcross;
  int n;

  float& depth(int k) const { return z[k * zStep]; }
  unsigned char& labelAt(int k) const { return label[k * labelStep]; }

  /// The grey-level edge between pixels k and k + 1: `along`, the difference along the line
  /// weighted 1-2-1 across it; `across`, the difference across the line on the same scale.
  void gradient(int k, int& along, int& across) const {
    const unsigned char* p = grey + k * greyStep;
    const unsigned char* q = p + greyStep;
    along = (q[-greyAcross] - p[-greyAcross]) + 2 * (q[0] - p[0]) + (q[greyAcross] - p[greyAcross]);
    across = (p[greyAcross] - p[-greyAcross]) + (q[greyAcross] - q[-greyAcross]);
  }

  /// The last pixel of the continuous surface (valid, no discontinuity) starting at `b`, looking
  /// at most `reach` pixels ahead.
  int runEnd(int b, int reach) const {
    int e = b;
    while (e + 1 < n && e + 1 <= b + reach && depth(e + 1) > 0.0f &&
           !isDiscontinuity(depth(e), depth(e + 1))) {
      ++e;
    }
    return e;
  }

  /// The first pixel of the continuous surface ending at `a`, looking at most `reach` pixels
  /// back.
  int runStart(int a, int reach) const {
    int s = a;
    while (s > 0 && s - 1 >= a - reach && depth(s - 1) > 0.0f &&
           !isDiscontinuity(depth(s - 1), depth(s))) {
      --s;
    }
    return s;
  }

  /// The last valid pixel before k, at most `maxGap` invalid pixels back; -1 when there is none.
  int previousValid(int k, int maxGap) const {
    for (int a = k - 1; a >= 0 && a >= k - 1 - maxGap; --a) {
      if (depth(a) > 0.0f) return a;
    }
    return -1;
  }

  /// Sets pixel k to depth `z` (one side of a discontinuity); returns whether it changed.
  bool assign(int k, float z) const {
    if (depth(k) == z || labelAt(k) == kDepthOutside) return false;
    depth(k) = z;
    labelAt(k) = kDepthFilled;
    return true;
  }
};

/// The strongest colour edge between pixels e and e + 1 for e in [lo, hi] whose normal is within
/// 45 degrees of the line and that is at least `minGradient` strong; -1 when there is none.
int strongestEdge(const Line& line, int lo, int hi, float minGradient) {
  int best = -1;
  int bestStrength = 0;
  for (int e = lo; e <= hi; ++e) {
    int along = 0, across = 0;
    line.gradient(e, along, across);
    const int strength = std::abs(along);
    if (strength < minGradient || strength < std::abs(across)) continue;
    if (best < 0 || strength > bestStrength) best = e, bestStrength = strength;
  }
  return best;
}

/// Moves the discontinuity between valid pixels a < b (invalid between them) to between pixels
/// e and e + 1: pixels up to e take a's depth, pixels after e take b's; pixels of the gap on
/// the background's side stay invalid. Returns the number of pixels changed.
int moveBoundary(const Line& line, int a, int b, int e) {
  const float left = line.depth(a), right = line.depth(b);
  const bool foregroundLeft = left < right;
  int changed = 0;
  for (int k = e + 1; k <= a; ++k) changed += line.assign(k, right);
  for (int k = b; k <= e; ++k) changed += line.assign(k, left);
  for (int k = a + 1; k < b; ++k) {
    if (foregroundLeft && k <= e) changed += line.assign(k, left);
    if (!foregroundLeft && k > e) changed += line.assign(k, right);
  }
  return changed;
}

/// Refines the discontinuity between valid pixel k of a line and the last valid pixel before it,
/// if there is one. `next`: the first pixel of the line still open to refinement, advanced past
/// the new boundary (pixels refined ahead are not refined twice). Returns the pixels changed.
int refineAt(const Line& line, int k, int& next, const EdgeRefinementOptions& o) {
  if (k < next) return 0;
  const int a = line.previousValid(k, o.maxGap), b = k;
  if (a < 0 || !isDiscontinuity(line.depth(a), line.depth(b))) return 0;
  const int lo = std::max({a - o.radius, line.runStart(a, o.radius), next - 1});
  const int hi = std::min(b - 1 + o.radius, line.runEnd(b, o.radius) - 1);
  const int e = strongestEdge(line, lo, hi, o.minGradient);
  next = std::max(b, e + 1) + 1;  // past the first pixel of the far side
  return e >= 0 ? moveBoundary(line, a, b, e) : 0;
}

/// starts[i] = 1 where a refinement may start at depth[i] (metres): valid, and its predecessor
/// on the line, previous[i], is invalid or across a jump. Branch-free, so that it vectorises: for
/// two valid depths the test below is isDiscontinuity(), written without its branches.
void markStarts(const float* depth, const float* previous, int n, unsigned char* starts) {
  using Def = EdgeAlignmentDefinition;
  for (int i = 0; i < n; ++i) {
    const float z = depth[i], p = previous[i];
    const bool jump = std::fabs(z - p) > Def::kJumpBase + Def::kJumpPerMetre * std::min(z, p);
    starts[i] = (z > 0.0f) & ((p <= 0.0f) | jump);
  }
}

/// Calls visit(i) for each i in [begin, end) with starts[i] != 0, in order, skipping zeros eight
/// at a time (starts are rare).
template <class Visit>
void forEachStart(const std::vector<unsigned char>& starts, int begin, int end, Visit&& visit) {
  int i = begin;
  while (i < end) {
    std::uint64_t word = 0;
    if (i + 8 <= end && (std::memcpy(&word, &starts[i], 8), word == 0)) {
      i += 8;
      continue;
    }
    if (starts[i]) visit(i);
    ++i;
  }
}

}  // namespace

int refineDepthEdges(cv::Mat& depth, cv::Mat& label, const cv::Mat& colorRgb,
                     const EdgeRefinementOptions& options) {
  options.validate();
  requireImage(depth, CV_32FC1, "edge refinement", "the depth (metres)");
  requireImage(label, CV_8UC1, depth.size(), "edge refinement", "the label (of the depth's size)");
  requireImage(colorRgb, CV_8UC3, depth.size(), "edge refinement",
               "the colour (of the depth's size)");
  if (depth.rows < 3 || depth.cols < 3) return 0;
  cv::Mat grey;
  cv::cvtColor(colorRgb, grey, cv::COLOR_RGB2GRAY);
  const std::ptrdiff_t greyRow = static_cast<std::ptrdiff_t>(grey.step1());
  int changed = 0;
  std::vector<unsigned char> starts(depth.cols, 0);
  for (int v = 1; v + 1 < depth.rows; ++v) {  // rows: the border rows have no neighbour line
    float* z = depth.ptr<float>(v);
    const Line row{
        z, label.ptr<unsigned char>(v), grey.ptr<unsigned char>(v), 1, 1, 1, greyRow, depth.cols};
    markStarts(z + 1, z, depth.cols - 1, starts.data() + 1);
    int next = 0;
    forEachStart(starts, 1, depth.cols, [&](int u) { changed += refineAt(row, u, next, options); });
  }
  // Columns, scanned together row by row in memory order (a column at a time would miss the
  // cache on every pixel).
  const std::ptrdiff_t depthRow = static_cast<std::ptrdiff_t>(depth.step1());
  const std::ptrdiff_t labelRow = static_cast<std::ptrdiff_t>(label.step1());
  std::vector<int> next(depth.cols, 0);
  for (int v = 1; v < depth.rows; ++v) {
    markStarts(depth.ptr<float>(v), depth.ptr<float>(v - 1), depth.cols, starts.data());
    forEachStart(starts, 1, depth.cols - 1, [&](int u) {
      const Line column{depth.ptr<float>(0) + u,
                        label.ptr<unsigned char>(0) + u,
                        grey.ptr<unsigned char>(0) + u,
                        depthRow,
                        labelRow,
                        greyRow,
                        1,
                        depth.rows};
      changed += refineAt(column, v, next[u], options);
    });
  }
  return changed;
}

}  // namespace geomr
