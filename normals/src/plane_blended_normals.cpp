#include "geomr/normals/plane_blended_normals.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>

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
  const int edgeRadius = mOptions.blending.snapNearEdges >= 0
                             ? mOptions.blending.snapNearEdges
                             : mOptions.normals.radius + mOptions.normals.smoothing;
  cv::Mat snap = edgeRadius > 0 ? depthEdgeMask(depth, mOptions.normals, edgeRadius) : cv::Mat();
  if (!snap.empty()) {
    // Only points that lie on the plane within half the labelling band snap: the foot of real
    // structure standing on the plane (a ball, a box) rises out of it within a few pixels.
    const PlaneDetectionOptions& det = mOptions.planes.detection;
    for (int v = 0; v < depth.rows; ++v) {
      const float* d = depth.ptr<float>(v);
      const int* l = r.planes.labels.ptr<int>(v);
      std::uint8_t* m = snap.ptr<std::uint8_t>(v);
      for (int u = 0; u < depth.cols; ++u) {
        if (!m[u]) continue;
        if (l[u] < 0) {
          m[u] = 0;
          continue;
        }
        const Eigen::Vector3d p = k.backproject(u, v, d[u]);
        const double band = 0.5 * (det.labelBase + det.labelPerMetre2 * d[u] * d[u]);
        if (std::abs(r.planes.planes[l[u]].distance({p.x(), p.y(), p.z()})) > band) m[u] = 0;
      }
    }
  }
  r.normals =
      blendNormals(r.depthNormals, r.planes.labels, r.planes.planes, mOptions.blending, snap);
  r.blendMs = msSince(start);
  return r;
}

}  // namespace geomr
