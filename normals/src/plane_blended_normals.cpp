#include "geomr/normals/plane_blended_normals.hpp"

#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "geomr/core/stopwatch.hpp"
#include "normal_detail.hpp"

namespace geomr {

namespace {

/// Makes `buffer` ready for this frame's output: its memory again when nothing but the stage
/// refers to it any more (the caller released the Result that shared it), else new memory.
void recycle(cv::Mat& buffer, cv::Size size, int type) {
  if (buffer.u != nullptr && CV_XADD(&buffer.u->refcount, 0) != 1) buffer.release();
  buffer.create(size, type);
}

}  // namespace

struct PlaneBlendedNormals::Workspace {
  detail::NormalScratch normals;
  cv::Mat depthNormals, blended;  ///< the last Result's images (shared with it)
};

PlaneBlendedNormals::PlaneBlendedNormals(const PlaneBlendedNormalsOptions& options)
    : mOptions(options), mTracker(options.planes), mWorkspace(std::make_unique<Workspace>()) {
  options.normals.validate();
  options.blending.validate();
}

PlaneBlendedNormals::PlaneBlendedNormals(const PlaneBlendedNormals& other)
    : mOptions(other.mOptions),
      mTracker(other.mTracker),
      mWorkspace(std::make_unique<Workspace>()) {}

PlaneBlendedNormals& PlaneBlendedNormals::operator=(const PlaneBlendedNormals& other) {
  if (this != &other) {
    mOptions = other.mOptions;
    mTracker = other.mTracker;
    mWorkspace = std::make_unique<Workspace>();
  }
  return *this;
}

PlaneBlendedNormals::PlaneBlendedNormals(PlaneBlendedNormals&&) noexcept = default;
PlaneBlendedNormals& PlaneBlendedNormals::operator=(PlaneBlendedNormals&&) noexcept = default;
PlaneBlendedNormals::~PlaneBlendedNormals() = default;

void PlaneBlendedNormals::snapMask(const cv::Mat& depth, const CameraIntrinsics& k,
                                   const PlaneDetection& planes, cv::Mat& snap) const {
  const int edgeRadius = mOptions.blending.snapNearEdges >= 0
                             ? mOptions.blending.snapNearEdges
                             : mOptions.normals.radius + mOptions.normals.smoothing;
  if (edgeRadius <= 0) {
    snap.release();
    return;
  }
  snap = depthEdgeMask(depth, mOptions.normals, edgeRadius);
  // Only points that lie on the plane within half the labelling band snap: the foot of real
  // structure standing on the plane (a ball, a box) rises out of it within a few pixels.
  const PlaneDetectionOptions& det = mOptions.planes.detection;
  const float base = 0.5f * static_cast<float>(det.labelBase);
  const float perZ2 = 0.5f * static_cast<float>(det.labelPerMetre2);
  std::vector<cv::Vec4f> coeffs;
  for (const Plane& p : planes.planes) {
    coeffs.emplace_back(static_cast<float>(p.normal.x()), static_cast<float>(p.normal.y()),
                        static_cast<float>(p.normal.z()), static_cast<float>(p.offset));
  }
  std::vector<float> xs(depth.cols);
  for (int u = 0; u < depth.cols; ++u) xs[u] = static_cast<float>((u - k.cx) / k.fx);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const int* l = planes.labels.ptr<int>(v);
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

PlaneBlendedNormals::Result PlaneBlendedNormals::process(
    const cv::Mat& depth, const CameraIntrinsics& k,
    const std::optional<RigidTransform>& cameraToWorld) {
  Result r;
  Stopwatch stage;
  Workspace& ws = *mWorkspace;
  recycle(ws.depthNormals, depth.size(), CV_32FC3);
  detail::estimateNormals(depth, k, mOptions.normals, ws.normals, ws.depthNormals);
  r.depthNormals = ws.depthNormals;
  r.normalsMs = stage.lapMs();
  r.planes = mTracker.update(depth, k, cameraToWorld);
  r.planesMs = stage.lapMs();
  cv::Mat snap;
  snapMask(depth, k, r.planes, snap);
  recycle(ws.blended, depth.size(), CV_32FC3);
  detail::blendNormals(r.depthNormals, r.planes.labels, r.planes.planes, mOptions.blending, snap,
                       ws.blended);
  r.normals = ws.blended;
  r.blendMs = stage.lapMs();
  return r;
}

}  // namespace geomr
