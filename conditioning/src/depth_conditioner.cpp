#include "geomr/conditioning/depth_conditioner.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/stopwatch.hpp"

namespace geomr {

namespace {

/// Registered sources need no warp: same camera, no distortion, identity extrinsics.
bool isRegistered(const RgbdFrame& f) {
  return f.depthIntrinsics == f.colorIntrinsics && !f.colorIntrinsics.hasDistortion() &&
         f.depthToColor.matrix().isIdentity(1e-12);
}

/// `k` without its lens distortion: the pinhole camera conditioning maps into.
CameraIntrinsics pinholeOf(CameraIntrinsics k) {
  k.distortion = {};
  return k;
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
  refineMs += o.refineMs;
  return *this;
}

ConditioningTimings ConditioningTimings::operator/(double frames) const {
  const double s = frames > 0.0 ? 1.0 / frames : 0.0;
  ConditioningTimings mean{mapMs * s, cropMs * s, fillMs * s, filterMs * s, totalMs * s};
  mean.refineMs = refineMs * s;
  return mean;
}

void DepthConditionerOptions::validate() const {
  mapping.validate();
  holes.validate();
  refinement.validate();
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
  Stopwatch total;
  if (!frame.hasDepth()) {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) + " has no depth");
  }
  frame.colorIntrinsics.validate("frame " + std::to_string(frame.index) + " colour camera");
  frame.depthIntrinsics.validate("frame " + std::to_string(frame.index) + " depth camera");
  const std::string who = "depth conditioning: frame " + std::to_string(frame.index);
  const cv::Size colorSize(frame.colorIntrinsics.width, frame.colorIntrinsics.height);
  requireImage(frame.color, CV_8UC3, colorSize, who, "the colour image (of its intrinsics' size)");

  ConditionedFrame out;
  out.index = frame.index;
  out.timestamp = frame.timestamp;
  out.cameraToWorld = frame.colorCameraToWorld();  // everything below is in the colour grid

  // 1. Depth into the colour frame (its pinhole camera when undistorting).
  Stopwatch stage;
  const bool undistort = mOptions.undistort && frame.colorIntrinsics.hasDistortion();
  const CameraIntrinsics color =
      undistort ? pinholeOf(frame.colorIntrinsics) : frame.colorIntrinsics;
  const cv::Mat colorImage =
      undistort ? undistortColor(frame.color, frame.colorIntrinsics) : frame.color;
  MappedDepth mapped;
  if (isRegistered(frame)) {
    requireImage(frame.depth, CV_32FC1, colorSize, who,
                 "the depth of a registered frame (of the colour image's size)");
    mapped = registeredDepth(frame.depth);
  } else if (mOptions.mapToColor) {
    mapped = mapDepthToColor(frame.depth, frame.depthIntrinsics, color, frame.depthToColor,
                             mOptions.mapping);
  } else {
    throw InputError("depth conditioning: frame " + std::to_string(frame.index) +
                     ": depth is not registered to colour and mapping is off");
  }
  out.timings.mapMs = stage.lapMs();

  // 2. Crop to the common field of view (decided once per sequence).
  const cv::Rect full(0, 0, colorImage.cols, colorImage.rows);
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
  out.color = colorImage(out.crop);
  out.intrinsics = color.cropped(out.crop);
  out.timings.cropMs = stage.lapMs();

  // 2b. Depth boundaries onto nearby colour edges: before filling and smoothing, which spread
  // depth from the boundary pixels and soften the jump.
  if (mOptions.refineEdges) {
    refineDepthEdges(out.depth, out.label, out.color, mOptions.refinement);
  }
  out.timings.refineMs = stage.lapMs();

  // 3. Fill small holes, guided by colour.
  if (mOptions.fillHoles) fillDepthHoles(out.depth, out.label, out.color, mOptions.holes);
  out.timings.fillMs = stage.lapMs();

  // 4. Edge-preserving smoothing over measured and filled pixels.
  if (mOptions.smooth) {
    const cv::Mat valid = (out.label == kDepthMeasured) | (out.label == kDepthFilled);
    const cv::Mat guide = mOptions.guide == FilterGuide::Color ? out.color : out.depth;
    out.depth = guidedFilter(out.depth, guide, mOptions.filter, valid);
  }
  out.timings.filterMs = stage.lapMs();
  out.timings.totalMs = total.elapsedMs();
  return out;
}

cv::Mat DepthConditioner::undistortColor(const cv::Mat& color, const CameraIntrinsics& distorted) {
  if (mRemapX.empty() || !(mRemapCamera == distorted)) {
    const cv::Matx33d k(distorted.fx, 0.0, distorted.cx, 0.0, distorted.fy, distorted.cy, 0.0, 0.0,
                        1.0);
    // Same camera matrix in and out: only the lens model changes, so the pinhole camera's pixel
    // (u, v) looks along the ray the distorted camera's projectPoints sends to its table entry.
    cv::initUndistortRectifyMap(k, distorted.distortion, cv::noArray(), k, color.size(), CV_16SC2,
                                mRemapX, mRemapY);
    mRemapCamera = distorted;
  }
  cv::Mat out;
  cv::remap(color, out, mRemapX, mRemapY, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace geomr
