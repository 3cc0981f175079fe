#include "geomr/fusion/tsdf_volume.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <sstream>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>
#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/stopwatch.hpp"
#include "marching_cubes_tables.hpp"

namespace geomr {

namespace {

using openvdb::Coord;
using FloatTree = openvdb::FloatTree;
using ColorTree = openvdb::Vec3STree;
using FloatLeaf = FloatTree::LeafNodeType;
using ColorLeaf = ColorTree::LeafNodeType;
using MaskTree = openvdb::MaskTree;
constexpr int kLeafDim = FloatLeaf::DIM;  // 8

/// Weight of an observation at a grazing angle or without a neighbour to estimate its angle.
constexpr float kMinObservationWeight = 0.05f;

void initOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

/// floor() as an int without a libm call (the baseline x86-64 target has no SSE4.1 roundss).
inline int floorToInt(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i));
}

inline int floorToInt(double x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<double>(i));
}

/// Nearest voxel of an index-space point.
inline Coord nearestVoxel(const Eigen::Vector3d& p) {
  return Coord(floorToInt(p.x() + 0.5), floorToInt(p.y() + 0.5), floorToInt(p.z() + 0.5));
}

/// 64-bit key of a voxel coordinate (21 bits per axis, offset so that negatives pack).
std::uint64_t packCoord(const Coord& c) {
  constexpr std::int64_t kOffset = 1 << 20;
  return (std::uint64_t(c.x() + kOffset) << 42) | (std::uint64_t(c.y() + kOffset) << 21) |
         std::uint64_t(c.z() + kOffset);
}

/// Throws InputError unless the pose is finite and rigid.
void checkPose(const RigidTransform& pose, const char* what) {
  const Eigen::Matrix3d& r = pose.rotation();
  const Eigen::Vector3d& t = pose.translation();
  if (!r.allFinite() || !t.allFinite()) {
    throw InputError(std::string(what) + ": camera-to-world pose has non-finite entries");
  }
  const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = r.determinant();
  if (ortho > 1e-3 || std::abs(det - 1.0) > 1e-3) {
    std::ostringstream s;
    s << what << ": camera-to-world pose is not rigid (|R^T R - I| = " << ortho
      << ", det R = " << det << ", tolerance 1e-3)";
    throw InputError(s.str());
  }
}

/// One block's share of the mesh: vertices keyed by (lower voxel of their edge, axis).
struct MeshChunk {
  std::vector<std::uint64_t> keys;
  std::vector<Eigen::Vector3f> positions;
  std::vector<std::array<std::uint8_t, 3>> colors;
  std::vector<std::array<std::uint32_t, 3>> triangles;  // local indices
};

// Corner offsets and edges of Bourke's cube (see marching_cubes_tables.hpp).
constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1},
                               {0, 1, 0}, {1, 1, 0}, {1, 1, 1}, {0, 1, 1}};
constexpr int kEdge[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                              {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

// --- integrate(), stage by stage ---------------------------------------------------------------

/// Blocks (block coordinates: voxel / 8) that one frame's truncation band touches.
struct TouchedBlocks {
  MaskTree blocks;
  std::size_t validPixels = 0;  ///< depth pixels in [minDepth, maxDepth]
};

/// Marks the blocks after `ca` that the segment from `ga` (in block `ca`) to `gb` (in block
/// `cb`, != ca) passes through, block index space: a 3D DDA (Amanatides & Woo 1987).
template <typename Mark>
inline void walkBlocks(const Eigen::Vector3f& ga, const Eigen::Vector3f& gb,
                       const Eigen::Vector3i& ca, const Eigen::Vector3i& cb, Mark& mark) {
  const Eigen::Vector3f dir = gb - ga;
  int cell[3] = {ca.x(), ca.y(), ca.z()}, step[3];
  float tMax[3], tDelta[3];
  for (int i = 0; i < 3; ++i) {
    step[i] = dir[i] > 0 ? 1 : -1;
    if (std::abs(dir[i]) < 1e-9f) {
      tMax[i] = tDelta[i] = std::numeric_limits<float>::infinity();
    } else {
      const float boundary = float(cell[i]) + (dir[i] > 0 ? 1.0f : 0.0f);
      tMax[i] = (boundary - ga[i]) / dir[i];
      tDelta[i] = 1.0f / std::abs(dir[i]);
    }
  }
  for (int guard = 0; guard < 64; ++guard) {
    const int axis = tMax[0] < tMax[1] ? (tMax[0] < tMax[2] ? 0 : 2) : (tMax[1] < tMax[2] ? 1 : 2);
    if (tMax[axis] > 1.0f) break;
    cell[axis] += step[axis];
    tMax[axis] += tDelta[axis];
    mark(Coord(cell[0], cell[1], cell[2]));
    if (cell[0] == cb.x() && cell[1] == cb.y() && cell[2] == cb.z()) break;
  }
}

/// Stage 1 of integrate(): the blocks the band [d - trunc, d + trunc] along each valid pixel's
/// ray passes through. Block b holds voxels 8b .. 8b + 7, whose cells cover the index-space
/// interval [8b - 0.5, 8b + 7.5). Neighbouring pixels almost always share the blocks of both
/// ends of their segment: those skip the walk. `rays` holds (x / z, y / z) per pixel.
TouchedBlocks findTouchedBlocks(const cv::Mat& depth, const Eigen::Vector2f* rays,
                                const RigidTransform& cameraToWorld, float minD, float maxD,
                                float trunc, double voxelSize) {
  const Eigen::Matrix3f rwcF = cameraToWorld.rotation().cast<float>();
  const Eigen::Vector3f twcF = cameraToWorld.translation().cast<float>();
  const float toBlock = float(1.0 / voxelSize) / kLeafDim, halfVoxelInBlocks = 0.5f / kLeafDim;
  tbb::enumerable_thread_specific<MaskTree> masks;
  std::atomic<std::size_t> validPixels{0};
  tbb::parallel_for(
      tbb::blocked_range<int>(0, depth.rows, 8), [&](const tbb::blocked_range<int>& r) {
        // Locals, not references into the closure (see ProjectiveUpdate::updateBlocks()).
        const float minD_ = minD, maxD_ = maxD, trunc_ = trunc, toBlock_ = toBlock;
        const float halfVoxelInBlocks_ = halfVoxelInBlocks;
        const Eigen::Matrix3f rwcF_ = rwcF;
        const Eigen::Vector3f twcF_ = twcF;
        const Eigen::Vector2f* const rays_ = rays;
        const int cols = depth.cols;
        MaskTree& mask = masks.local();
        openvdb::tree::ValueAccessor<MaskTree> acc(mask);
        std::size_t valid = 0;
        Coord lastMarked(std::numeric_limits<int>::max());
        auto mark = [&](const Coord& c) {
          if (c != lastMarked) {
            acc.setValueOn(c);
            lastMarked = c;
          }
        };
        for (int v = r.begin(); v < r.end(); ++v) {
          const float* row = depth.ptr<float>(v);
          const Eigen::Vector2f* rayRow = rays_ + std::size_t(v) * cols;
          Eigen::Vector3i lastA(std::numeric_limits<int>::max(), 0, 0), lastB = lastA;
          for (int u = 0; u < cols; ++u) {
            const float d = row[u];
            if (!(d >= minD_ && d <= maxD_)) continue;
            ++valid;
            const Eigen::Vector3f ray(rayRow[u].x(), rayRow[u].y(), 1.0f);
            const float halfBand = trunc_ / ray.norm();  // truncation in units of z along this ray
            const Eigen::Vector3f dirWorld = rwcF_ * ray;
            const float zNear = std::max(0.0f, d - halfBand), zFar = d + halfBand;
            const Eigen::Vector3f ga = (twcF_ + dirWorld * zNear) * toBlock_ +
                                       Eigen::Vector3f::Constant(halfVoxelInBlocks_);
            const Eigen::Vector3f gb = (twcF_ + dirWorld * zFar) * toBlock_ +
                                       Eigen::Vector3f::Constant(halfVoxelInBlocks_);
            const Eigen::Vector3i ca(floorToInt(ga.x()), floorToInt(ga.y()), floorToInt(ga.z()));
            const Eigen::Vector3i cb(floorToInt(gb.x()), floorToInt(gb.y()), floorToInt(gb.z()));
            if (ca == lastA && cb == lastB) continue;
            lastA = ca;
            lastB = cb;
            mark(Coord(ca.x(), ca.y(), ca.z()));
            if (ca != cb) walkBlocks(ga, gb, ca, cb, mark);
          }
        }
        validPixels += valid;
      });
  TouchedBlocks touched;
  touched.validPixels = validPixels.load();
  for (MaskTree& mask : masks) touched.blocks.topologyUnion(mask);
  return touched;
}

/// Stage 3 of integrate(): observation weights, cos^2 of the angle between the pixel's ray and
/// the measured surface (normal from central differences of the back-projected depth), at
/// least kMinObservationWeight. The error of a projective distance grows as 1 / cos (a depth
/// error, or half a pixel of lateral error, seen along a slanted ray), so cos^2 is its inverse
/// variance (KinectFusion weights by cos). Grazing rays also write negative distances just
/// outside a convex surface near its silhouette (behind the far end of a short chord); with unit
/// weights that pulls an analytic sphere outwards by up to 0.3 voxels, with cos^2 by about 0.1
/// (tests/fusion/test_tsdf.cpp). CV_32FC1 of the depth's size.
cv::Mat observationWeights(const cv::Mat& depth, const Eigen::Vector2f* rays, float minD,
                           float maxD, float trunc) {
  cv::Mat weights(depth.size(), CV_32FC1, cv::Scalar(kMinObservationWeight));
  const float jump = 0.5f * trunc;
  const int cols = depth.cols, rows = depth.rows;
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const tbb::blocked_range<int>& r) {
    for (int v = r.begin(); v < r.end(); ++v) {
      const float* row = depth.ptr<float>(v);
      const float* up = v > 0 ? depth.ptr<float>(v - 1) : nullptr;
      const float* down = v + 1 < rows ? depth.ptr<float>(v + 1) : nullptr;
      const Eigen::Vector2f* rayRow = rays + std::size_t(v) * cols;
      const Eigen::Vector2f* rayUp = v > 0 ? rayRow - cols : nullptr;
      const Eigen::Vector2f* rayDown = down ? rayRow + cols : nullptr;
      float* out = weights.ptr<float>(v);
      auto usable = [&](float dn, float d) {
        return dn >= minD && dn <= maxD && std::abs(dn - d) <= jump;
      };
      auto point = [](const Eigen::Vector2f& ray, float d) {
        return Eigen::Vector3f(ray.x() * d, ray.y() * d, d);
      };
      for (int u = 0; u < cols; ++u) {
        const float d = row[u];
        if (!(d >= minD && d <= maxD)) continue;
        const Eigen::Vector3f c = point(rayRow[u], d);
        // Central differences, one-sided where a neighbour is missing or across a depth jump.
        const bool right = u + 1 < cols && usable(row[u + 1], d);
        const bool left = u > 0 && usable(row[u - 1], d);
        const bool below = down && usable(down[u], d);
        const bool above = up && usable(up[u], d);
        if (!(right || left) || !(below || above)) continue;
        const Eigen::Vector3f tu = (right ? point(rayRow[u + 1], row[u + 1]) : c) -
                                   (left ? point(rayRow[u - 1], row[u - 1]) : c);
        const Eigen::Vector3f tv =
            (below ? point(rayDown[u], down[u]) : c) - (above ? point(rayUp[u], up[u]) : c);
        const Eigen::Vector3f nrm = tu.cross(tv);
        const float len2 = nrm.squaredNorm() * c.squaredNorm();
        if (len2 <= 0.0f) continue;
        const float dot = nrm.dot(c);
        out[u] = std::max(kMinObservationWeight, dot * dot / len2);  // cos^2
      }
    }
  });
  return weights;
}

/// The leaves of the three grids for the touched blocks, in one order (stage 2 of integrate()).
struct BlockLeaves {
  std::vector<FloatLeaf*> tsdf, weight;
  std::vector<ColorLeaf*> color;  // empty without a colour grid
  std::size_t allocated = 0;      // blocks new to the volume
};

/// Stage 4 of integrate(): the projective update of every voxel of a block, with the frame's
/// constants (camera frame: x right, y down, z forward; pixels; metres).
struct ProjectiveUpdate {
  Eigen::Matrix3f rcw;                  ///< world-to-camera rotation
  Eigen::Vector3f tcw;                  ///< world-to-camera translation
  Eigen::Vector3f stepX, stepY, stepZ;  ///< camera-frame offset of one voxel along world x, y, z
  float voxel = 0.0f, fx = 0.0f, fy = 0.0f, cx = 0.0f, cy = 0.0f;
  float uMax = 0.0f, vMax = 0.0f;  ///< projections at or beyond these miss the image
  float minD = 0.0f, maxD = 0.0f, trunc = 0.0f, maxW = 0.0f;
  float zSkip = 0.0f;     ///< voxels nearer than this cannot be in front of a valid depth's band
  float edgeJump = 0.0f;  ///< largest depth step inside a patch that is interpolated
  bool bilinear = false;
  const std::array<double, 5>* distortion = nullptr;  ///< null without lens distortion
  const float* depth = nullptr;
  std::size_t depthStride = 0;
  const float* weights = nullptr;  ///< observation weights; null: weight 1
  std::size_t weightStride = 0;
  const std::uint8_t* color = nullptr;  ///< RGB; null: no colour update
  std::size_t colorStride = 0;

  static ProjectiveUpdate forFrame(const cv::Mat& depth, const cv::Mat& weights,
                                   const cv::Mat& color, const CameraIntrinsics& k,
                                   const RigidTransform& cameraToWorld,
                                   const TsdfVolumeOptions& o) {
    ProjectiveUpdate p;
    const Eigen::Matrix3d rwc = cameraToWorld.rotation();
    p.rcw = rwc.transpose().cast<float>();
    p.tcw = (-(rwc.transpose() * cameraToWorld.translation())).cast<float>();
    p.voxel = float(o.voxelSize);
    p.stepX = p.rcw.col(0) * p.voxel;
    p.stepY = p.rcw.col(1) * p.voxel;
    p.stepZ = p.rcw.col(2) * p.voxel;
    p.fx = float(k.fx), p.fy = float(k.fy), p.cx = float(k.cx), p.cy = float(k.cy);
    p.uMax = float(depth.cols) - 0.5f;
    p.vMax = float(depth.rows) - 0.5f;
    p.minD = float(o.minDepth), p.maxD = float(o.maxDepth), p.trunc = float(o.truncation);
    p.maxW = o.maxWeight;
    p.zSkip = std::max(p.minD - p.trunc, 1e-6f);
    p.edgeJump = 0.5f * p.trunc;
    p.bilinear = o.interpolateDepth && depth.cols >= 2 && depth.rows >= 2;
    if (k.hasDistortion()) p.distortion = &k.distortion;
    p.depth = depth.ptr<float>();
    p.depthStride = depth.step1();
    if (!weights.empty()) {
      p.weights = weights.ptr<float>();
      p.weightStride = weights.step1();
    }
    if (!color.empty()) {
      p.color = color.ptr<std::uint8_t>();
      p.colorStride = color.step1();
    }
    return p;
  }

  /// Projects the 8 voxels of a row along z starting at camera-frame point `p0`: their depth
  /// `z`, pixel (u, v) and ray length per unit z `scale`.
  void projectRow(const Eigen::Vector3f& p0, float* zs, float* us, float* vs, float* scale) const {
    for (int kk = 0; kk < kLeafDim; ++kk) {
      const float x = p0.x() + stepZ.x() * float(kk), y = p0.y() + stepZ.y() * float(kk);
      const float z = p0.z() + stepZ.z() * float(kk);
      const float invZ = 1.0f / std::max(z, 1e-6f);
      const float xn = x * invZ, yn = y * invZ;
      zs[kk] = z;
      us[kk] = fx * xn + cx;
      vs[kk] = fy * yn + cy;
      scale[kk] = std::sqrt(1.0f + xn * xn + yn * yn);
    }
    if (distortion) {
      for (int kk = 0; kk < kLeafDim; ++kk) {
        double xd = (us[kk] - cx) / fx, yd = (vs[kk] - cy) / fy;
        distortNormalised(*distortion, xd, yd);
        us[kk] = fx * float(xd) + cx;
        vs[kk] = fy * float(yd) + cy;
      }
    }
  }

  /// Measured depth at pixel (u, v) (nearest pixel (iu, iv)) for a voxel at depth z, or -1
  /// when the voxel is to be left alone (no valid depth, or farther than the band behind it);
  /// a valid depth is >= minDepth >= 0. Bilinear depth moves d by less than edgeJump: "far behind"
  /// is decided on the nearest pixel, and depth is interpolated only near the band.
  float measuredDepth(float u, float v, int iu, int iv, float z, float scale) const {
    float d = depth[std::size_t(iv) * depthStride + iu];
    if (!(d >= minD && d <= maxD)) return -1.0f;
    const float sdfNearest = (d - z) * scale;
    const float margin = edgeJump * scale;
    if (sdfNearest < -trunc - margin) return -1.0f;
    if (bilinear && sdfNearest < trunc + margin && u >= 0.0f && v >= 0.0f && u < uMax - 0.5f &&
        v < vMax - 0.5f) {
      // Bilinear depth inside a continuous 2 x 2 patch: the measured surface between pixel
      // centres, not the staircase of the nearest pixel.
      const int u0 = int(u), v0 = int(v);
      const float au = u - float(u0), av = v - float(v0);
      const float* r0 = depth + std::size_t(v0) * depthStride + u0;
      const float* r1 = r0 + depthStride;
      const float d00 = r0[0], d01 = r0[1], d10 = r1[0], d11 = r1[1];
      const float lo = std::min(std::min(d00, d01), std::min(d10, d11));
      const float hi = std::max(std::max(d00, d01), std::max(d10, d11));
      // Written so that a NaN among the four fails the test.
      if (d00 >= minD && d01 >= minD && d10 >= minD && d11 >= minD && hi - lo < edgeJump) {
        const float top = d00 + au * (d01 - d00), bottom = d10 + au * (d11 - d10);
        d = top + av * (bottom - top);
      }
    }
    return d;
  }

  /// Updates the observed voxels of blocks [begin, end) of `leaves`: running weighted averages
  /// of the truncated distance and (when the frame has colour) of the colour.
  void updateBlocks(const BlockLeaves& leaves, std::size_t begin, std::size_t end) const {
    // A local copy, not `this`: the compiler must otherwise reload every constant after each
    // store through a float pointer (it may alias them).
    const ProjectiveUpdate c = *this;
    for (std::size_t l = begin; l < end; ++l) {
      FloatLeaf& tLeaf = *leaves.tsdf[l];
      FloatLeaf& wLeaf = *leaves.weight[l];
      ColorLeaf* cLeaf = c.color ? leaves.color[l] : nullptr;
      float* tBuf = tLeaf.buffer().data();
      float* wBuf = wLeaf.buffer().data();
      openvdb::Vec3s* cBuf = cLeaf ? cLeaf->buffer().data() : nullptr;
      const Coord& origin = tLeaf.origin();
      const Eigen::Vector3f base =
          c.rcw *
              (Eigen::Vector3f(float(origin.x()), float(origin.y()), float(origin.z())) * c.voxel) +
          c.tcw;
      for (int i = 0; i < kLeafDim; ++i) {
        for (int j = 0; j < kLeafDim; ++j) {
          // One row of 8 voxels along z (contiguous in the leaf buffer): project, then update.
          float zs[kLeafDim], us[kLeafDim], vs[kLeafDim], scale[kLeafDim];
          c.projectRow(base + c.stepX * float(i) + c.stepY * float(j), zs, us, vs, scale);
          const openvdb::Index rowStart = openvdb::Index((i << 6) | (j << 3));
          for (int kk = 0; kk < kLeafDim; ++kk) {
            const float z = zs[kk], u = us[kk], v = vs[kk];
            if (z < c.zSkip || !(u >= -0.5f && u < c.uMax && v >= -0.5f && v < c.vMax)) continue;
            const int iu = int(u + 0.5f), iv = int(v + 0.5f);
            const float d = c.measuredDepth(u, v, iu, iv, z, scale[kk]);
            if (d < 0.0f) continue;
            const float sdf = (d - z) * scale[kk];
            if (sdf < -c.trunc) continue;
            const openvdb::Index n = rowStart + openvdb::Index(kk);
            const float obs = std::min(sdf, c.trunc);
            const float wObs = c.weights ? c.weights[std::size_t(iv) * c.weightStride + iu] : 1.0f;
            const float w = wBuf[n];
            const float wNew = w + wObs;
            const float inv = 1.0f / wNew;
            tBuf[n] = (tBuf[n] * w + obs * wObs) * inv;
            // Colour only from observations inside the band: free space in front says nothing
            // about the surface's colour (and skipping it saves much of the colour traffic).
            if (cBuf && sdf < c.trunc) {
              const std::uint8_t* rgb = c.color + std::size_t(iv) * c.colorStride + 3 * iu;
              openvdb::Vec3s& avg = cBuf[n];
              avg = openvdb::Vec3s((avg.x() * w + float(rgb[0]) * wObs) * inv,
                                   (avg.y() * w + float(rgb[1]) * wObs) * inv,
                                   (avg.z() * w + float(rgb[2]) * wObs) * inv);
            }
            wBuf[n] = std::min(wNew, c.maxW);
            tLeaf.setValueOn(n);
            wLeaf.setValueOn(n);
            if (cLeaf) cLeaf->setValueOn(n);
          }
        }
      }
    }
  }
};

// --- rayCast() ---------------------------------------------------------------------------------

/// Read accessors of the grids, one set per TBB task.
struct GridReaders {
  openvdb::FloatGrid::ConstAccessor tsdf, weight;
  std::optional<openvdb::Vec3SGrid::ConstAccessor> color;
};

/// One pixel's ray in voxel index space: origin + dir * z at depth z along the optical axis.
struct IndexRay {
  Eigen::Vector3d cam;  ///< camera-frame direction with z = 1
  double norm = 1.0;    ///< metres per unit z
  Eigen::Vector3d origin, dir;
};

/// A hit of rayCast(): camera-frame unit normal facing the camera, and RGB.
struct SurfaceSample {
  Eigen::Vector3f normal, rgb;
};

}  // namespace

void TsdfVolumeOptions::validate() const {
  auto fail = [](const std::string& m) { throw PreconditionError("TsdfVolumeOptions: " + m); };
  if (!(std::isfinite(voxelSize) && voxelSize > 0.0)) {
    fail("voxel size " + std::to_string(voxelSize) + " m must be finite and > 0");
  }
  if (!(std::isfinite(truncation) && truncation >= 2.0 * voxelSize)) {
    fail("truncation " + std::to_string(truncation) + " m must be at least 2 voxels (" +
         std::to_string(2.0 * voxelSize) + " m)");
  }
  if (truncation > 64.0 * voxelSize) {
    fail("truncation " + std::to_string(truncation) + " m is more than 64 voxels");
  }
  if (!(std::isfinite(maxWeight) && maxWeight > 0.0f)) {
    fail("max weight " + std::to_string(maxWeight) + " must be finite and > 0");
  }
  if (!(std::isfinite(minWeight) && minWeight >= 0.0f && minWeight <= maxWeight)) {
    fail("min weight " + std::to_string(minWeight) + " must be in [0, max weight]");
  }
  if (!(std::isfinite(minDepth) && std::isfinite(maxDepth) && minDepth >= 0.0 &&
        minDepth < maxDepth)) {
    fail("depth range [" + std::to_string(minDepth) + ", " + std::to_string(maxDepth) +
         "] m must be finite with 0 <= min < max");
  }
}

struct TsdfVolume::Impl {
  TsdfVolumeOptions options;
  openvdb::FloatGrid::Ptr tsdf;
  openvdb::FloatGrid::Ptr weight;
  openvdb::Vec3SGrid::Ptr color;  // null without colour
  std::size_t frames = 0;

  // Incremental meshing: per-block chunks and the blocks changed since the last extraction.
  std::unordered_map<std::uint64_t, MeshChunk> chunks;
  MaskTree dirtyBlocks;  // block coordinates (voxel / 8) of blocks changed since the last mesh

  float trunc() const { return static_cast<float>(options.truncation); }
  float minWeight() const { return options.minWeight; }

  /// Trilinear distance (and optionally colour) at index-space point `p`; false unless all 8
  /// corners are observed with weight >= minWeight. `grad` receives the gradient of the
  /// trilinear cell in metres per voxel.
  template <typename FloatAcc, typename ColorAcc>
  bool trilinear(FloatAcc& tsdfAcc, FloatAcc& weightAcc, ColorAcc* colorAcc,
                 const Eigen::Vector3d& p, float& f, Eigen::Vector3f* grad,
                 Eigen::Vector3f* rgb) const {
    const Coord base(floorToInt(p.x()), floorToInt(p.y()), floorToInt(p.z()));
    const Eigen::Vector3d fl(base.x(), base.y(), base.z());
    const float fx = float(p.x() - fl.x()), fy = float(p.y() - fl.y()), fz = float(p.z() - fl.z());
    float v[2][2][2];
    const FloatLeaf* leaf = tsdfAcc.probeConstLeaf(base);
    if (leaf && (base.x() & 7) < 7 && (base.y() & 7) < 7 && (base.z() & 7) < 7) {
      // All 8 corners in one block (67 % of cells): read its buffer and mask directly.
      const openvdb::Index o = FloatLeaf::coordToOffset(base);
      const FloatLeaf* wLeaf = options.minWeight > 0.0f ? weightAcc.probeConstLeaf(base) : nullptr;
      const float* values = leaf->buffer().data();
      const auto& mask = leaf->getValueMask();
      for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 2; ++j) {
          for (int k = 0; k < 2; ++k) {
            const openvdb::Index n = o + openvdb::Index((i << 6) + (j << 3) + k);
            if (!mask.isOn(n)) return false;
            if (wLeaf && wLeaf->getValue(n) < options.minWeight) return false;
            v[i][j][k] = values[n];
          }
        }
      }
    } else {
      if (!leaf) return false;  // corner (0, 0, 0) is not observed
      for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 2; ++j) {
          for (int k = 0; k < 2; ++k) {
            const Coord c = base.offsetBy(i, j, k);
            if (!tsdfAcc.probeValue(c, v[i][j][k])) return false;
            if (options.minWeight > 0.0f && weightAcc.getValue(c) < options.minWeight) {
              return false;
            }
          }
        }
      }
    }
    const float x00 = v[0][0][0] + fx * (v[1][0][0] - v[0][0][0]);
    const float x01 = v[0][0][1] + fx * (v[1][0][1] - v[0][0][1]);
    const float x10 = v[0][1][0] + fx * (v[1][1][0] - v[0][1][0]);
    const float x11 = v[0][1][1] + fx * (v[1][1][1] - v[0][1][1]);
    const float y0 = x00 + fy * (x10 - x00);
    const float y1 = x01 + fy * (x11 - x01);
    f = y0 + fz * (y1 - y0);
    if (grad) {
      auto lerp2 = [&](int axis, int side) {
        // Bilinear value on the face `axis` = side.
        float a, b, c, d, s, t;
        if (axis == 0) {
          a = v[side][0][0], b = v[side][1][0], c = v[side][0][1], d = v[side][1][1];
          s = fy, t = fz;
        } else if (axis == 1) {
          a = v[0][side][0], b = v[1][side][0], c = v[0][side][1], d = v[1][side][1];
          s = fx, t = fz;
        } else {
          a = v[0][0][side], b = v[1][0][side], c = v[0][1][side], d = v[1][1][side];
          s = fx, t = fy;
        }
        const float e0 = a + s * (b - a), e1 = c + s * (d - c);
        return e0 + t * (e1 - e0);
      };
      *grad = Eigen::Vector3f(lerp2(0, 1) - lerp2(0, 0), lerp2(1, 1) - lerp2(1, 0),
                              lerp2(2, 1) - lerp2(2, 0));
    }
    if (rgb && colorAcc) {
      const Coord c = nearestVoxel(p);
      const openvdb::Vec3s col = colorAcc->getValue(c);
      *rgb = Eigen::Vector3f(col.x(), col.y(), col.z());
    }
    return true;
  }

  /// Records that the voxels of the block at `origin` (voxel coordinates) changed. extractMesh()
  /// re-meshes it and the 7 blocks whose cubes reach into it (those at -x, -y, -z).
  void markDirty(const Coord& origin) {
    dirtyBlocks.setValueOn(Coord(origin.x() >> 3, origin.y() >> 3, origin.z() >> 3));
  }

  MeshChunk meshBlock(const Coord& origin) const;

  /// Stage 2 of integrate(): allocates the touched blocks in the three grids (serial: OpenVDB
  /// trees are not safe to grow concurrently) and marks them dirty for extractMesh().
  BlockLeaves allocateBlocks(const MaskTree& touched) {
    BlockLeaves leaves;
    openvdb::tree::ValueAccessor<FloatTree> tAcc(tsdf->tree()), wAcc(weight->tree());
    std::optional<openvdb::tree::ValueAccessor<ColorTree>> cAcc;
    if (color) cAcc.emplace(color->tree());
    openvdb::tree::ValueAccessor<MaskTree> dirtyAcc(dirtyBlocks);
    const std::size_t count = touched.activeVoxelCount();
    leaves.tsdf.reserve(count);
    leaves.weight.reserve(count);
    if (color) leaves.color.reserve(count);
    for (auto it = touched.cbeginValueOn(); it; ++it) {
      const Coord b = it.getCoord();  // block coordinates -> voxel coordinates of its origin
      const Coord origin(b.x() * kLeafDim, b.y() * kLeafDim, b.z() * kLeafDim);
      FloatLeaf* t = tAcc.probeLeaf(origin);
      if (!t) {
        t = tAcc.touchLeaf(origin);
        ++leaves.allocated;
      }
      leaves.tsdf.push_back(t);
      leaves.weight.push_back(wAcc.touchLeaf(origin));
      if (cAcc) leaves.color.push_back(cAcc->touchLeaf(origin));
      dirtyAcc.setValueOn(b);
    }
    return leaves;
  }

  /// Stage 4 of integrate(): `update` of every touched block, one block per task item.
  void updateBlocks(const BlockLeaves& leaves, const ProjectiveUpdate& update) {
    const bool useColor = update.color != nullptr;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.tsdf.size(), 4),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        update.updateBlocks(leaves, r.begin(), r.end());
                      });
    // Blocks touched by a colourless frame still need the colour grid's topology.
    if (color && !useColor) {
      for (std::size_t l = 0; l < leaves.tsdf.size(); ++l) {
        leaves.color[l]->setValueMask(leaves.tsdf[l]->getValueMask());
      }
    }
  }

  GridReaders readers(bool withColor) const {
    GridReaders r{tsdf->getConstAccessor(), weight->getConstAccessor(), std::nullopt};
    if (withColor) r.color.emplace(color->getConstAccessor());
    return r;
  }

  /// Trilinear distance at depth `z` on `ray`; false outside observed voxels. `skip` receives
  /// the depth where the ray leaves the absent block around the sample's nearest voxel (no
  /// sample before it can be valid), or `z` where the block exists.
  bool sampleRay(GridReaders& acc, const IndexRay& ray, double z, float& f,
                 double* skip = nullptr) const {
    const Eigen::Vector3d p = ray.origin + ray.dir * z;
    const Coord nearest = nearestVoxel(p);
    if (!acc.tsdf.probeConstLeaf(nearest)) {
      if (skip) {
        double exit = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {
          const double o = double(nearest[a] & ~(kLeafDim - 1));
          if (ray.dir[a] > 1e-12) exit = std::min(exit, (o + kLeafDim - 0.5 - p[a]) / ray.dir[a]);
          if (ray.dir[a] < -1e-12) exit = std::min(exit, (o - 0.5 - p[a]) / ray.dir[a]);
        }
        *skip = z + exit;
      }
      return false;
    }
    if (skip) *skip = z;
    using ColorAcc = openvdb::Vec3SGrid::ConstAccessor;
    return trilinear(acc.tsdf, acc.weight, static_cast<ColorAcc*>(nullptr), p, f, nullptr, nullptr);
  }

  /// Regula falsi on the bracket [zPos, zNeg] of a crossing (distances fPos > 0 > fNeg): the
  /// clamped far side makes one linear step inaccurate.
  double regulaFalsi(GridReaders& acc, const IndexRay& ray, double zPos, float fPos, double zNeg,
                     float fNeg) const {
    for (int it = 0; it < 3; ++it) {
      const double zm = zPos + (zNeg - zPos) * fPos / (fPos - fNeg);
      float fm = 0.0f;
      if (!sampleRay(acc, ray, zm, fm)) break;
      if (fm > 0.0f) {
        zPos = zm;
        fPos = fm;
      } else {
        zNeg = zm;
        fNeg = fm;
      }
    }
    return zPos + (zNeg - zPos) * fPos / (fPos - fNeg);
  }

  /// The ray stepped from unknown space (last unknown sample at `zPrev`) onto the negative side
  /// of a band at (z, f): walks back in half voxels to its positive side, if it has one, and
  /// refines the crossing there. Nullopt for the back of a surface seen only from behind.
  std::optional<double> crossingFromUnknown(GridReaders& acc, const IndexRay& ray, double minDepth,
                                            double zPrev, double z, float f) const {
    const double halfVoxelZ = 0.5 * options.voxelSize / ray.norm;
    for (double zz = z - halfVoxelZ; zz >= minDepth && zz > zPrev - halfVoxelZ; zz -= halfVoxelZ) {
      float g = 0.0f;
      if (!sampleRay(acc, ray, zz, g)) break;
      if (g > 0.0f) return regulaFalsi(acc, ray, zz, g, z, f);
      z = zz;
      f = g;
    }
    return std::nullopt;
  }

  /// Depth of the first crossing from positive to negative distance along `ray` in
  /// [minDepth, maxDepth]: sphere tracing through observed voxels, steps of `unknownStep`
  /// metres (or to the end of an absent block) through unknown space.
  std::optional<double> firstCrossing(GridReaders& acc, const IndexRay& ray,
                                      const RayCastOptions& ro, double unknownStep) const {
    const double voxel = options.voxelSize;
    double z = ro.minDepth, zPrev = z;
    float fPrev = 0.0f;
    bool prevValid = false;
    while (z <= ro.maxDepth) {
      float f = 0.0f;
      double skipTo = z;
      if (!sampleRay(acc, ray, z, f, &skipTo)) {
        prevValid = false;
        zPrev = z;
        z = std::max(z + unknownStep / ray.norm, skipTo + 1e-4 / ray.norm);
        continue;
      }
      if (f < 0.0f) {
        // A crossing, or the back of a surface seen only from behind.
        if (prevValid && fPrev > 0.0f) return regulaFalsi(acc, ray, zPrev, fPrev, z, f);
        return crossingFromUnknown(acc, ray, ro.minDepth, zPrev, z, f);
      }
      prevValid = true;
      fPrev = f;
      zPrev = z;
      z += std::max(0.5 * voxel, 0.75 * double(f)) / ray.norm;
    }
    return std::nullopt;
  }

  /// Normal (camera frame, facing along -ray.cam) and colour of the surface at index-space `p`:
  /// central differences of the trilinear field one voxel apart, the cell gradient where a
  /// neighbour is unobserved. `rwc`: camera-to-world rotation.
  SurfaceSample surfaceAt(GridReaders& acc, const IndexRay& ray, const Eigen::Vector3d& p,
                          const Eigen::Matrix3d& rwc) const {
    using ColorAcc = openvdb::Vec3SGrid::ConstAccessor;
    ColorAcc* const kNoColor = nullptr;
    SurfaceSample s{Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero()};
    float f = 0.0f, fp[3], fm[3];
    Eigen::Vector3f grad;
    bool central = true;
    for (int a = 0; a < 3 && central; ++a) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d[a] = 1.0;
      central = trilinear(acc.tsdf, acc.weight, kNoColor, p + d, fp[a], nullptr, nullptr) &&
                trilinear(acc.tsdf, acc.weight, kNoColor, p - d, fm[a], nullptr, nullptr);
    }
    if (!trilinear(acc.tsdf, acc.weight, acc.color ? &*acc.color : nullptr, p, f, &grad, &s.rgb)) {
      // The refined point can sit in a cell the march did not sample; keep the depth.
      grad.setZero();
    }
    if (central) grad = Eigen::Vector3f(fp[0] - fm[0], fp[1] - fm[1], fp[2] - fm[2]);
    s.normal = rwc.transpose().cast<float>() * grad;
    if (s.normal.norm() > 0.0f) s.normal.normalize();
    if (s.normal.dot(ray.cam.cast<float>()) > 0.0f) s.normal = -s.normal;
    return s;
  }

  /// Undistorted (x / z, y / z) of every pixel of `k`, row-major; cached for the last intrinsics.
  const std::vector<Eigen::Vector2f>& rayTable(const CameraIntrinsics& k) {
    if (rays.empty() || !(raysFor == k)) {
      rays.resize(std::size_t(k.width) * k.height);
      tbb::parallel_for(0, k.height, [&](int v) {
        for (int u = 0; u < k.width; ++u) {
          const Eigen::Vector3d r = k.backproject(u, v, 1.0);
          rays[std::size_t(v) * k.width + u] = Eigen::Vector2f(float(r.x()), float(r.y()));
        }
      });
      raysFor = k;
    }
    return rays;
  }
  std::vector<Eigen::Vector2f> rays;
  CameraIntrinsics raysFor;
};

TsdfVolume::TsdfVolume(const TsdfVolumeOptions& options) : mImpl(std::make_unique<Impl>()) {
  options.validate();
  initOpenVdb();
  mImpl->options = options;
  const auto transform = openvdb::math::Transform::createLinearTransform(options.voxelSize);
  mImpl->tsdf = openvdb::FloatGrid::create(static_cast<float>(options.truncation));
  mImpl->tsdf->setTransform(transform);
  mImpl->tsdf->setName("tsdf");
  mImpl->tsdf->setGridClass(openvdb::GRID_LEVEL_SET);
  mImpl->weight = openvdb::FloatGrid::create(0.0f);
  mImpl->weight->setTransform(transform->copy());
  mImpl->weight->setName("weight");
  if (options.color) {
    mImpl->color = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    mImpl->color->setTransform(transform->copy());
    mImpl->color->setName("color");
  }
}

TsdfVolume::~TsdfVolume() = default;
TsdfVolume::TsdfVolume(TsdfVolume&&) noexcept = default;
TsdfVolume& TsdfVolume::operator=(TsdfVolume&&) noexcept = default;

const TsdfVolumeOptions& TsdfVolume::options() const { return mImpl->options; }
std::size_t TsdfVolume::framesIntegrated() const { return mImpl->frames; }

IntegrationStats TsdfVolume::integrate(const cv::Mat& depth, const CameraIntrinsics& k,
                                       const RigidTransform& cameraToWorld, const cv::Mat& color) {
  const Stopwatch total;
  Impl& m = *mImpl;
  const TsdfVolumeOptions& o = m.options;
  k.validate("TSDF integrate intrinsics");
  const cv::Size size(k.width, k.height);
  requireImage(depth, CV_32FC1, size, "TsdfVolume::integrate", "the depth (metres)");
  requireOptionalImage(color, CV_8UC3, size, "TsdfVolume::integrate", "the colour (RGB)");
  checkPose(cameraToWorld, "TSDF integrate");
  const bool useColor = m.color && !color.empty();
  const float minD = float(o.minDepth), maxD = float(o.maxDepth), trunc = m.trunc();
  const Eigen::Vector2f* rays = m.rayTable(k).data();  // (x / z, y / z) per pixel

  IntegrationStats stats;
  const TouchedBlocks touched =
      findTouchedBlocks(depth, rays, cameraToWorld, minD, maxD, trunc, o.voxelSize);
  stats.validPixels = touched.validPixels;
  if (stats.validPixels == 0) {
    throw InputError("TSDF integrate: the depth image has no valid pixel in [" +
                     std::to_string(o.minDepth) + ", " + std::to_string(o.maxDepth) + "] m");
  }
  const BlockLeaves leaves = m.allocateBlocks(touched.blocks);
  stats.blocks = leaves.tsdf.size();
  stats.newBlocks = leaves.allocated;
  stats.allocateMs = total.elapsedMs();

  const cv::Mat weights =
      o.angleWeighting ? observationWeights(depth, rays, minD, maxD, trunc) : cv::Mat();
  const Stopwatch update;
  m.updateBlocks(leaves, ProjectiveUpdate::forFrame(depth, weights, useColor ? color : cv::Mat(), k,
                                                    cameraToWorld, o));
  stats.updateMs = update.elapsedMs();
  stats.totalMs = total.elapsedMs();
  ++m.frames;
  return stats;
}

std::size_t TsdfVolume::prune() {
  Impl& m = *mImpl;
  std::atomic<std::size_t> removed{0};
  const float minW = m.options.minWeight;
  if (minW > 0.0f) {
    std::vector<FloatLeaf*> tLeaves, wLeaves;
    std::vector<ColorLeaf*> cLeaves;
    m.tsdf->tree().getNodes(tLeaves);
    for (FloatLeaf* t : tLeaves) {
      wLeaves.push_back(m.weight->tree().probeLeaf(t->origin()));
      if (m.color) cLeaves.push_back(m.color->tree().probeLeaf(t->origin()));
    }
    std::vector<char> changed(tLeaves.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tLeaves.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t l = r.begin(); l < r.end(); ++l) {
                          FloatLeaf* t = tLeaves[l];
                          FloatLeaf* w = wLeaves[l];
                          if (!w) continue;
                          std::size_t count = 0;
                          for (openvdb::Index n = 0; n < FloatLeaf::SIZE; ++n) {
                            if (!t->isValueOn(n) || w->getValue(n) >= minW) continue;
                            t->setValueOff(n, m.tsdf->background());
                            w->setValueOff(n, 0.0f);
                            if (m.color) cLeaves[l]->setValueOff(n, openvdb::Vec3s(0.0f));
                            ++count;
                          }
                          if (count) changed[l] = 1;
                          removed += count;
                        }
                      });
    for (std::size_t l = 0; l < tLeaves.size(); ++l) {
      if (changed[l]) m.markDirty(tLeaves[l]->origin());
    }
  }
  // Blocks without an observed voxel become background tiles again.
  std::vector<Coord> emptyBlocks;
  for (auto it = m.tsdf->tree().cbeginLeaf(); it; ++it) {
    if (it->isEmpty()) emptyBlocks.push_back(it->origin());
  }
  for (const Coord& origin : emptyBlocks) m.markDirty(origin);
  openvdb::tools::pruneInactive(m.tsdf->tree());
  openvdb::tools::pruneInactive(m.weight->tree());
  if (m.color) openvdb::tools::pruneInactive(m.color->tree());
  return removed.load();
}

TsdfMemoryStats TsdfVolume::memoryStats() const {
  TsdfMemoryStats s;
  s.blocks = mImpl->tsdf->tree().leafCount();
  s.activeVoxels = mImpl->tsdf->tree().activeVoxelCount();
  s.bytes = mImpl->tsdf->memUsage() + mImpl->weight->memUsage() +
            (mImpl->color ? mImpl->color->memUsage() : 0);
  return s;
}

std::optional<std::pair<float, float>> TsdfVolume::voxel(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d p = world / mImpl->options.voxelSize;
  const Coord c = nearestVoxel(p);
  float value = 0.0f;
  if (!mImpl->tsdf->tree().probeValue(c, value)) return std::nullopt;
  return std::make_pair(value, mImpl->weight->tree().getValue(c));
}

std::optional<float> TsdfVolume::sampleDistance(const Eigen::Vector3d& world) const {
  auto tAcc = mImpl->tsdf->getConstAccessor();
  auto wAcc = mImpl->weight->getConstAccessor();
  float f = 0.0f;
  using ColorAcc = openvdb::Vec3SGrid::ConstAccessor;
  if (!mImpl->trilinear(tAcc, wAcc, static_cast<ColorAcc*>(nullptr),
                        world / mImpl->options.voxelSize, f, nullptr, nullptr)) {
    return std::nullopt;
  }
  return f;
}

RayCastResult TsdfVolume::rayCast(const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
                                  const RayCastOptions& ro) const {
  k.validate("TSDF ray cast intrinsics");
  checkPose(cameraToWorld, "TSDF ray cast");
  if (!(ro.minDepth >= 0.0 && ro.maxDepth > ro.minDepth && std::isfinite(ro.maxDepth))) {
    throw PreconditionError("RayCastOptions: depth range must be finite with 0 <= min < max");
  }
  const Impl& m = *mImpl;
  const double voxel = m.options.voxelSize, trunc = m.options.truncation;
  const bool wantColor = ro.color && m.color;
  RayCastResult out;
  out.depth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  out.normals = cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar::all(0));
  if (wantColor) out.color = cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar::all(0));
  const Eigen::Matrix3d rwc = cameraToWorld.rotation();
  const Eigen::Vector3d originIdx = cameraToWorld.translation() / voxel;
  // Unknown space is crossed in steps no longer than the band is thick on one side.
  const double unknownStep = std::min(0.5 * kLeafDim * voxel, trunc);
  tbb::parallel_for(tbb::blocked_range<int>(0, k.height, 4), [&](const tbb::blocked_range<int>& r) {
    GridReaders acc = m.readers(wantColor);
    for (int v = r.begin(); v < r.end(); ++v) {
      for (int u = 0; u < k.width; ++u) {
        IndexRay ray;
        ray.cam = k.backproject(u, v, 1.0);  // z = 1
        ray.norm = ray.cam.norm();
        ray.origin = originIdx;
        ray.dir = rwc * ray.cam / voxel;  // index units per unit z
        const std::optional<double> zHit = m.firstCrossing(acc, ray, ro, unknownStep);
        if (!zHit) continue;
        const SurfaceSample s = m.surfaceAt(acc, ray, ray.origin + ray.dir * *zHit, rwc);
        out.depth.at<float>(v, u) = float(*zHit);
        out.normals.at<cv::Vec3f>(v, u) = cv::Vec3f(s.normal.x(), s.normal.y(), s.normal.z());
        if (wantColor) {
          out.color.at<cv::Vec3b>(v, u) =
              cv::Vec3b(cv::saturate_cast<uchar>(s.rgb.x()), cv::saturate_cast<uchar>(s.rgb.y()),
                        cv::saturate_cast<uchar>(s.rgb.z()));
        }
      }
    }
  });
  return out;
}

MeshChunk TsdfVolume::Impl::meshBlock(const Coord& origin) const {
  constexpr int kN = kLeafDim + 1;  // the block's voxels and one layer of its +x, +y, +z neighbours
  struct Sample {
    float f;
    bool valid;
    openvdb::Vec3s rgb;
  };
  std::array<Sample, kN * kN * kN> s;
  auto at = [&](int i, int j, int kk) -> Sample& { return s[(i * kN + j) * kN + kk]; };
  auto tAcc = tsdf->getConstAccessor();
  auto wAcc = weight->getConstAccessor();
  std::optional<openvdb::Vec3SGrid::ConstAccessor> cAcc;
  if (color) cAcc.emplace(color->getConstAccessor());
  bool any = false;
  for (int i = 0; i < kN; ++i) {
    for (int j = 0; j < kN; ++j) {
      for (int kk = 0; kk < kN; ++kk) {
        const Coord c = origin.offsetBy(i, j, kk);
        Sample& x = at(i, j, kk);
        x.valid = tAcc.probeValue(c, x.f) &&
                  (options.minWeight <= 0.0f || wAcc.getValue(c) >= options.minWeight);
        x.rgb = cAcc ? cAcc->getValue(c) : openvdb::Vec3s(0.0f);
        any |= x.valid;
      }
    }
  }
  MeshChunk chunk;
  if (!any) return chunk;
  // Local vertex ids by (lower corner in the 9^3 sample block, axis).
  std::vector<int> vertexId(kN * kN * kN * 3, -1);
  const float clamp = 0.999f * trunc();
  const float voxel = float(options.voxelSize);
  for (int i = 0; i < kLeafDim; ++i) {
    for (int j = 0; j < kLeafDim; ++j) {
      for (int kk = 0; kk < kLeafDim; ++kk) {
        const Sample* corner[8];
        int cube = 0;
        bool ok = true;
        for (int c = 0; c < 8 && ok; ++c) {
          corner[c] = &at(i + kCorner[c][0], j + kCorner[c][1], kk + kCorner[c][2]);
          ok = corner[c]->valid;
          if (corner[c]->f < 0.0f) cube |= 1 << c;
        }
        if (!ok || cube == 0 || cube == 255) continue;
        const unsigned edges = detail::edgeTable[cube];
        // A sign change from a voxel clamped to +trunc to one well behind a surface (below
        // -trunc / 2) is an occlusion edge (free space seen beside an object next to the inside
        // of its band), not a surface; at grazing angles a real surface's positive side can be
        // clamped too, but its negative side is then near zero.
        bool spurious = false;
        for (int e = 0; e < 12; ++e) {
          if (!(edges & (1u << e))) continue;
          const float fa = corner[kEdge[e][0]]->f, fb = corner[kEdge[e][1]]->f;
          if (std::max(fa, fb) >= clamp && std::min(fa, fb) <= -0.5f * trunc()) spurious = true;
        }
        if (spurious) continue;
        int ids[12];
        for (int e = 0; e < 12; ++e) {
          if (!(edges & (1u << e))) continue;
          const int a = kEdge[e][0], b = kEdge[e][1];
          int lo = a, hi = b;
          int axis = 0;
          for (int q = 0; q < 3; ++q) {
            if (kCorner[a][q] != kCorner[b][q]) {
              axis = q;
              if (kCorner[a][q] > kCorner[b][q]) std::swap(lo, hi);
            }
          }
          const int li = i + kCorner[lo][0], lj = j + kCorner[lo][1], lk = kk + kCorner[lo][2];
          int& id = vertexId[((li * kN + lj) * kN + lk) * 3 + axis];
          if (id < 0) {
            const Sample& sa = *corner[lo];
            const Sample& sb = *corner[hi];
            const float t = sa.f / (sa.f - sb.f);
            Eigen::Vector3f pos(float(origin.x() + li), float(origin.y() + lj),
                                float(origin.z() + lk));
            pos[axis] += t;
            id = int(chunk.positions.size());
            chunk.positions.push_back(pos * voxel);
            chunk.keys.push_back((packCoord(origin.offsetBy(li, lj, lk)) << 2) | unsigned(axis));
            if (color) {
              const openvdb::Vec3s rgb = sa.rgb + (sb.rgb - sa.rgb) * t;
              chunk.colors.push_back({cv::saturate_cast<std::uint8_t>(rgb.x()),
                                      cv::saturate_cast<std::uint8_t>(rgb.y()),
                                      cv::saturate_cast<std::uint8_t>(rgb.z())});
            }
          }
          ids[e] = id;
        }
        for (int t = 0; detail::triTable[cube][t] != -1; t += 3) {
          // Wound so that (b - a) x (c - a) points to free space (checked on a sphere).
          chunk.triangles.push_back({std::uint32_t(ids[detail::triTable[cube][t]]),
                                     std::uint32_t(ids[detail::triTable[cube][t + 1]]),
                                     std::uint32_t(ids[detail::triTable[cube][t + 2]])});
        }
      }
    }
  }
  return chunk;
}

Mesh TsdfVolume::extractMesh() {
  Impl& m = *mImpl;
  // Re-mesh the dirty blocks that exist; forget chunks of blocks that went away.
  std::unordered_set<std::uint64_t> dirty;
  for (auto it = m.dirtyBlocks.cbeginValueOn(); it; ++it) {
    const Coord b = it.getCoord();
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 2; ++k)
          dirty.insert(packCoord(
              Coord((b.x() - i) * kLeafDim, (b.y() - j) * kLeafDim, (b.z() - k) * kLeafDim)));
  }
  std::vector<Coord> work;
  work.reserve(dirty.size());
  {
    auto acc = m.tsdf->getConstAccessor();
    for (const std::uint64_t key : dirty) {
      constexpr std::int64_t kOffset = 1 << 20;
      const Coord c(int(std::int64_t(key >> 42) - kOffset),
                    int(std::int64_t((key >> 21) & 0x1FFFFF) - kOffset),
                    int(std::int64_t(key & 0x1FFFFF) - kOffset));
      if (acc.probeConstLeaf(c)) {
        work.push_back(c);
      } else {
        m.chunks.erase(key);
      }
    }
  }
  std::vector<MeshChunk> fresh(work.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, work.size(), 8),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i < r.end(); ++i)
                        fresh[i] = m.meshBlock(work[i]);
                    });
  for (std::size_t i = 0; i < work.size(); ++i) {
    const std::uint64_t key = packCoord(work[i]);
    if (fresh[i].triangles.empty()) {
      m.chunks.erase(key);
    } else {
      m.chunks[key] = std::move(fresh[i]);
    }
  }
  m.dirtyBlocks.clear();

  // Weld: an edge vertex computed by two blocks (cubes at a block's +x/+y/+z side) is one vertex.
  Mesh mesh;
  std::size_t vertexCount = 0, triangleCount = 0;
  for (const auto& [key, chunk] : m.chunks) {
    vertexCount += chunk.positions.size();
    triangleCount += chunk.triangles.size();
  }
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  index.reserve(vertexCount);
  mesh.positions.reserve(vertexCount);
  mesh.indices.reserve(3 * triangleCount);
  if (m.color) mesh.colors.reserve(vertexCount);
  // Chunks in a fixed order (by block key) so that a mesh does not depend on hash order.
  std::vector<std::uint64_t> order;
  order.reserve(m.chunks.size());
  for (const auto& entry : m.chunks) order.push_back(entry.first);
  std::sort(order.begin(), order.end());
  std::vector<std::uint32_t> local;
  for (const std::uint64_t key : order) {
    const MeshChunk& chunk = m.chunks.at(key);
    local.resize(chunk.positions.size());
    for (std::size_t v = 0; v < chunk.positions.size(); ++v) {
      const auto [it, inserted] =
          index.try_emplace(chunk.keys[v], std::uint32_t(mesh.positions.size()));
      if (inserted) {
        mesh.positions.push_back(chunk.positions[v]);
        if (m.color) mesh.colors.push_back(chunk.colors[v]);
      }
      local[v] = it->second;
    }
    for (const auto& t : chunk.triangles) {
      mesh.indices.insert(mesh.indices.end(), {local[t[0]], local[t[1]], local[t[2]]});
    }
  }
  return mesh;
}

void TsdfVolume::writeVdb(const std::string& path) const {
  namespace fs = std::filesystem;
  const fs::path p(path);
  const std::string tmp = (p.parent_path() / ("." + p.stem().string() + ".tmp.vdb")).string();
  openvdb::GridPtrVec grids{mImpl->tsdf, mImpl->weight};
  if (mImpl->color) grids.push_back(mImpl->color);
  try {
    openvdb::io::File file(tmp);
    file.write(grids);
    file.close();
  } catch (const openvdb::Exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw InputError("cannot write VDB '" + path + "': " + e.what());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
  }
}

}  // namespace geomr
