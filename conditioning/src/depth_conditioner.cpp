#include "geomr/conditioning/depth_conditioner.hpp"

#include <chrono>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"

namespace geomr {

namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Registered sources need no warp: same camera, no distortion, identity extrinsics.
bool isRegistered(const RgbdFrame& f) {
  return f.depthIntrinsics == f.colorIntrinsics && !f.colorIntrinsics.hasDistortion() &&
         f.depthToColor.matrix().isIdentity(1e-12);
}

/// Labels of depth already in the colour grid: measured where valid, hole elsewhere.
MappedDepth registeredDepth(const cv::Mat& depth) {
  MappedDepth m;
  m.depth = depth.clone();
  m.label = cv::Mat(depth.size(), CV_8UC1);
  for (int v = 0; v < depth.rows; ++v) {
    float* z = m.depth.ptr<float>(v);
    uchar* l = m.label.ptr<uchar>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const bool valid = z[u] > 0.0f && std::isfinite(z[u]);
      if (!valid) z[u] = 0.0f;
      l[u] = valid ? kDepthMeasured : kDepthHole;
    }
  }
  return m;
}

}  // namespace

ConditioningTimings& ConditioningTimings::operator+=(const ConditioningTimings& o) {
  mapMs += o.mapMs;
  cropMs += o.cropMs;
  fillMs += o.fillMs;
  filterMs += o.filterMs;
  totalMs += o.totalMs;
  return *this;
}

ConditioningTimings ConditioningTimings::operator/(double frames) const {
  const double s = frames > 0.0 ? 1.0 / frames : 0.0;
  return {mapMs * s, cropMs * s, fillMs * s, filterMs * s, totalMs * s};
}

void DepthConditionerOptions::validate() const {
  mapping.validate();
  holes.validate();
  filter.validate();
  if (!(cropCoverage > 0.0 && cropCoverage <= 1.0)) {
    throw PreconditionError("DepthConditionerOptions: cropCoverage " +
                            std::to_string(cropCoverage) + " (expected in (0, 1])");
  }
  if (cropRect &&
      (cropRect->width <= 0 || cropRect->height <= 0 || cropRect->x < 0 || cropRect->y < 0)) {
    throw PreconditionError("DepthConditionerOptions: crop rectangle must have a positive size");
  }
}

cv::Mat ConditionedFrame::validity() const {
  cv::Mat v(label.size(), CV_8UC1, cv::Scalar(0));
  v.setTo(255, label == kDepthMeasured);
  v.setTo(128, label == kDepthFilled);
  return v;
}

DepthConditioner::DepthConditioner(const DepthConditionerOptions& options) : mOptions(options) {
  mOptions.validate();
  if (mOptions.crop && mOptions.cropRect) mCrop = mOptions.cropRect;
}

ConditionedFrame DepthConditioner::process(const RgbdFrame& frame) {
  const auto start = Clock::now();
  if (!frame.hasDepth()) {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) + " has no depth");
  }
  if (frame.color.empty() || frame.color.type() != CV_8UC3) {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) +
                     " needs a CV_8UC3 colour image");
  }
  frame.colorIntrinsics.validate("frame " + std::to_string(frame.index) + " colour camera");
  frame.depthIntrinsics.validate("frame " + std::to_string(frame.index) + " depth camera");
  if (frame.color.cols != frame.colorIntrinsics.width ||
      frame.color.rows != frame.colorIntrinsics.height) {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) +
                     ": colour image size differs from its intrinsics");
  }

  ConditionedFrame out;
  out.index = frame.index;
  out.timestamp = frame.timestamp;
  out.cameraToWorld = frame.cameraToWorld;

  // 1. Depth into the colour frame.
  auto t = Clock::now();
  MappedDepth mapped;
  if (isRegistered(frame)) {
    if (frame.depth.size() != frame.color.size()) {
      throw InputError("depth conditioning: frame " + std::to_string(frame.index) + ": depth " +
                       std::to_string(frame.depth.cols) + " x " + std::to_string(frame.depth.rows) +
                       " and colour " + std::to_string(frame.color.cols) + " x " +
                       std::to_string(frame.color.rows) +
                       " differ but the source says they are registered");
    }
    mapped = registeredDepth(frame.depth);
  } else if (mOptions.mapToColor) {
    mapped = mapDepthToColor(frame.depth, frame.depthIntrinsics, frame.colorIntrinsics,
                             frame.depthToColor, mOptions.mapping);
  } else {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) +
                     ": depth is not registered to colour and mapping is off");
  }
  out.timings.mapMs = msSince(t);

  // 2. Crop to the common field of view (decided once per sequence).
  t = Clock::now();
  const cv::Rect full(0, 0, frame.color.cols, frame.color.rows);
  if (!mOptions.crop) {
    out.crop = full;
  } else {
    if (!mCrop) mCrop = commonFieldOfView(mapped.label, mOptions.cropCoverage);
    if ((*mCrop & full) != *mCrop) {
      throw InputError("depth conditioning: crop rectangle exceeds the " +
                       std::to_string(full.width) + " x " + std::to_string(full.height) +
                       " colour image");
    }
    out.crop = *mCrop;
  }
  // Views, not copies: depth and label are this call's own buffers, colour is only read (a copy
  // of 2.4 MB of fresh memory per frame costs milliseconds in page faults).
  out.depth = mapped.depth(out.crop);
  out.label = mapped.label(out.crop);
  out.color = frame.color(out.crop);
  out.intrinsics = frame.colorIntrinsics.cropped(out.crop);
  out.timings.cropMs = msSince(t);

  // 3. Fill small holes, guided by colour.
  t = Clock::now();
  if (mOptions.fillHoles) fillDepthHoles(out.depth, out.label, out.color, mOptions.holes);
  out.timings.fillMs = msSince(t);

  // 4. Edge-preserving smoothing over measured and filled pixels.
  t = Clock::now();
  if (mOptions.smooth) {
    const cv::Mat valid = (out.label == kDepthMeasured) | (out.label == kDepthFilled);
    const cv::Mat guide = mOptions.guide == FilterGuide::Color ? out.color : out.depth;
    out.depth = guidedFilter(out.depth, guide, mOptions.filter, valid);
  }
  out.timings.filterMs = msSince(t);
  out.timings.totalMs = msSince(start);
  return out;
}

}  // namespace geomr
