#include "geomr/normals/plane_blended_normals.hpp"

#include <cmath>
#include <cstdint>
#include <vector>

#include "geomr/core/stopwatch.hpp"

namespace geomr {

PlaneBlendedNormals::PlaneBlendedNormals(const PlaneBlendedNormalsOptions& options)
    : mOptions(options), mTracker(options.planes) {
  options.normals.validate();
  options.blending.validate();
}

PlaneBlendedNormals::Result PlaneBlendedNormals::process(
    const cv::Mat& depth, const CameraIntrinsics& k,
    const std::optional<RigidTransform>& cameraToWorld) {
  Result r;
  Stopwatch stage;
  r.depthNormals = estimateNormals(depth, k, mOptions.normals);
  r.normalsMs = stage.lapMs();
  r.planes = mTracker.update(depth, k, cameraToWorld);
  r.planesMs = stage.lapMs();
  const int edgeRadius = mOptions.blending.snapNearEdges >= 0
                             ? mOptions.blending.snapNearEdges
                             : mOptions.normals.radius + mOptions.normals.smoothing;
  cv::Mat snap = edgeRadius > 0 ? depthEdgeMask(depth, mOptions.normals, edgeRadius) : cv::Mat();
  if (!snap.empty()) {
    // Only points that lie on the plane within half the labelling band snap: the foot of real
    // structure standing on the plane (a ball, a box) rises out of it within a few pixels.
    const PlaneDetectionOptions& det = mOptions.planes.detection;
    const float base = 0.5f * static_cast<float>(det.labelBase);
    const float perZ2 = 0.5f * static_cast<float>(det.labelPerMetre2);
    std::vector<cv::Vec4f> coeffs;
    for (const Plane& p : r.planes.planes) {
      coeffs.emplace_back(static_cast<float>(p.normal.x()), static_cast<float>(p.normal.y()),
                          static_cast<float>(p.normal.z()), static_cast<float>(p.offset));
    }
    std::vector<float> xs(depth.cols);
    for (int u = 0; u < depth.cols; ++u) xs[u] = static_cast<float>((u - k.cx) / k.fx);
    for (int v = 0; v < depth.rows; ++v) {
      const float* d = depth.ptr<float>(v);
      const int* l = r.planes.labels.ptr<int>(v);
      std::uint8_t* m = snap.ptr<std::uint8_t>(v);
      const float y = static_cast<float>((v - k.cy) / k.fy);
      for (int u = 0; u < depth.cols; ++u) {
        if (!m[u]) continue;
        if (l[u] < 0) {
          m[u] = 0;
          continue;
        }
        const float z = d[u];
        const cv::Vec4f& c = coeffs[l[u]];
        const float distance = std::abs((c[0] * xs[u] + c[1] * y + c[2]) * z + c[3]);
        if (distance > base + perZ2 * z * z) m[u] = 0;
      }
    }
  }
  r.normals =
      blendNormals(r.depthNormals, r.planes.labels, r.planes.planes, mOptions.blending, snap);
  r.blendMs = stage.lapMs();
  return r;
}

}  // namespace geomr
