#include "geomr/normals/plane_blended_normals.hpp"

#include <chrono>

namespace geomr {

namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}
}  // namespace

PlaneBlendedNormals::PlaneBlendedNormals(const PlaneBlendedNormalsOptions& options)
    : mOptions(options), mTracker(options.planes) {
  options.normals.validate();
  options.blending.validate();
}

PlaneBlendedNormals::Result PlaneBlendedNormals::process(
    const cv::Mat& depth, const CameraIntrinsics& k,
    const std::optional<RigidTransform>& cameraToWorld) {
  Result r;
  auto start = Clock::now();
  r.depthNormals = estimateNormals(depth, k, mOptions.normals);
  r.normalsMs = msSince(start);
  start = Clock::now();
  r.planes = mTracker.update(depth, k, cameraToWorld);
  r.planesMs = msSince(start);
  start = Clock::now();
  r.normals = blendNormals(r.depthNormals, r.planes.labels, r.planes.planes, mOptions.blending);
  r.blendMs = msSince(start);
  return r;
}

}  // namespace geomr
