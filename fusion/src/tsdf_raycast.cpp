// Ray cast of a TsdfVolume (docs/design.md section 5, "Ray cast"): per view, the blocks that can
// hold a zero crossing as a mask tree and a per-tile lower bound of the depth where rays meet them;
// per pixel, OpenVDB's hierarchical DDA over that mask tree from the tile's bound (one step per
// absent node or block), a march inside the blocks in steps of the sampled distance, and the first
// positive-to-negative crossing refined by regula falsi on trilinear samples.

#include "tsdf_raycast.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include <openvdb/math/DDA.h>
#include <openvdb/math/Ray.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <opencv2/core.hpp>

namespace geomr::tsdf {

// --- trilinear reads ----------------------------------------------------------------------------

TrilinearReader::TrilinearReader(const FloatTree& tsdf, const FloatTree& weight, float minWeight)
    : mTsdf(tsdf), mWeight(weight), mMinWeight(minWeight) {}

bool TrilinearReader::corners(const Coord& base, float v[2][2][2]) {
  const Coord origin(base.x() & ~(kLeafDim - 1), base.y() & ~(kLeafDim - 1),
                     base.z() & ~(kLeafDim - 1));
  if (origin != mCached.origin) {  // rays sample one block many times in a row
    const FloatLeaf* leaf = mTsdf.probeConstLeaf(base);
    const FloatLeaf* wLeaf = leaf && mMinWeight > 0.0f ? mWeight.probeConstLeaf(base) : nullptr;
    mCached = {origin, leaf ? leaf->buffer().data() : nullptr,
               leaf ? &leaf->getValueMask() : nullptr, wLeaf ? wLeaf->buffer().data() : nullptr};
  }
  if (!mCached.values) return false;  // corner (0, 0, 0) is not observed
  if ((base.x() & 7) < 7 && (base.y() & 7) < 7 && (base.z() & 7) < 7) {
    // All 8 corners in one block (67 % of cells): read its buffer and mask directly.
    const openvdb::Index o = FloatLeaf::coordToOffset(base);
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) {
        for (int k = 0; k < 2; ++k) {
          const openvdb::Index n = o + openvdb::Index((i << 6) + (j << 3) + k);
          if (!mCached.mask->isOn(n)) return false;
          if (mCached.weights && mCached.weights[n] < mMinWeight) return false;
          v[i][j][k] = mCached.values[n];
        }
      }
    }
    return true;
  }
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 2; ++j) {
      for (int k = 0; k < 2; ++k) {
        const Coord c = base.offsetBy(i, j, k);
        if (!mTsdf.probeValue(c, v[i][j][k])) return false;
        if (mMinWeight > 0.0f && mWeight.getValue(c) < mMinWeight) return false;
      }
    }
  }
  return true;
}

bool TrilinearReader::distance(const Eigen::Vector3d& p, float& f) {
  const Coord base(floorToInt(p.x()), floorToInt(p.y()), floorToInt(p.z()));
  float v[2][2][2];
  if (!corners(base, v)) return false;
  const float fx = float(p.x() - base.x()), fy = float(p.y() - base.y()),
              fz = float(p.z() - base.z());
  const float x00 = v[0][0][0] + fx * (v[1][0][0] - v[0][0][0]);
  const float x01 = v[0][0][1] + fx * (v[1][0][1] - v[0][0][1]);
  const float x10 = v[0][1][0] + fx * (v[1][1][0] - v[0][1][0]);
  const float x11 = v[0][1][1] + fx * (v[1][1][1] - v[0][1][1]);
  const float y0 = x00 + fy * (x10 - x00);
  const float y1 = x01 + fy * (x11 - x01);
  f = y0 + fz * (y1 - y0);
  return true;
}

bool TrilinearReader::distance(const Eigen::Vector3d& p, float& f, Eigen::Vector3f& grad) {
  const Coord base(floorToInt(p.x()), floorToInt(p.y()), floorToInt(p.z()));
  float v[2][2][2];
  if (!corners(base, v)) return false;
  const float fr[3] = {float(p.x() - base.x()), float(p.y() - base.y()), float(p.z() - base.z())};
  // Bilinear value on the face `axis` = side.
  auto face = [&](int axis, int side) {
    float a, b, c, d;
    int s, t;
    if (axis == 0) {
      a = v[side][0][0], b = v[side][1][0], c = v[side][0][1], d = v[side][1][1], s = 1, t = 2;
    } else if (axis == 1) {
      a = v[0][side][0], b = v[1][side][0], c = v[0][side][1], d = v[1][side][1], s = 0, t = 2;
    } else {
      a = v[0][0][side], b = v[1][0][side], c = v[0][1][side], d = v[1][1][side], s = 0, t = 1;
    }
    const float e0 = a + fr[s] * (b - a), e1 = c + fr[s] * (d - c);
    return e0 + fr[t] * (e1 - e0);
  };
  const float f0 = face(2, 0), f1 = face(2, 1);
  f = f0 + fr[2] * (f1 - f0);
  grad = Eigen::Vector3f(face(0, 1) - face(0, 0), face(1, 1) - face(1, 0), f1 - f0);
  return true;
}

namespace {

using VdbRay = openvdb::math::Ray<double>;
/// Hierarchical DDA over a mask tree from the root's children (level 2) down to the leaves (8^3
/// blocks).
using BlockHdda =
    openvdb::math::VolumeHDDA<MaskTree, VdbRay, MaskTree::RootNodeType::ChildNodeType::LEVEL>;

/// One pixel's ray in voxel index space: origin + dir * z at depth z along the optical axis.
struct IndexRay {
  Eigen::Vector3d cam;  ///< camera-frame direction with z = 1
  double norm = 1.0;    ///< metres per unit z
  Eigen::Vector3d origin, dir;
};

/// The depths [first, second] of `ray` within [zMin, zMax] whose points are inside the volume's
/// index range (|p| <= kMaxIndexPoint on each axis: slab clipping); nullopt when there are none.
/// Beyond it there is no voxel to hit, and no coordinate there may become an int.
std::optional<std::pair<double, double>> clipToIndexRange(const IndexRay& ray, double zMin,
                                                          double zMax) {
  for (int a = 0; a < 3; ++a) {
    const double o = ray.origin[a], d = ray.dir[a];
    if (d == 0.0) {
      if (!(std::abs(o) <= kMaxIndexPoint)) return std::nullopt;
      continue;
    }
    const double t0 = (-kMaxIndexPoint - o) / d, t1 = (kMaxIndexPoint - o) / d;
    zMin = std::max(zMin, std::min(t0, t1));
    zMax = std::min(zMax, std::max(t0, t1));
  }
  if (!(zMin <= zMax)) return std::nullopt;  // also a NaN from an infinite origin
  return std::make_pair(zMin, zMax);
}

/// True when some voxel of the cells that start in `leaf` (its own voxels and the layer of its
/// +x, +y and +z neighbours that its last cells reach) holds a distance below `clamped`: only
/// there can a trilinear sample be below the truncation, so only there can the field cross zero.
/// Reads raw buffers: unobserved voxels hold the background (+truncation), which never counts.
bool reachesBand(const FloatLeaf& leaf, openvdb::tree::ValueAccessor<const FloatTree>& acc,
                 float clamped) {
  constexpr int n = kLeafDim;
  const float* own = leaf.buffer().data();
  float lowest = own[0];
  for (openvdb::Index i = 1; i < FloatLeaf::SIZE; ++i) lowest = std::min(lowest, own[i]);
  if (lowest < clamped) return true;
  const Coord o = leaf.origin();
  for (int d = 1; d < 8; ++d) {  // the 7 neighbours at +x, +y, +z and their diagonals
    const int dx = d & 1, dy = (d >> 1) & 1, dz = (d >> 2) & 1;
    const FloatLeaf* next = acc.probeConstLeaf(o.offsetBy(dx * n, dy * n, dz * n));
    if (!next) continue;
    const float* values = next->buffer().data();
    // Their voxels with local coordinate 0 on each axis that is offset (the touching layer).
    for (int i = 0; i < (dx ? 1 : n); ++i) {
      for (int j = 0; j < (dy ? 1 : n); ++j) {
        for (int k = 0; k < (dz ? 1 : n); ++k) {
          if (values[(i << 6) + (j << 3) + k] < clamped) return true;
        }
      }
    }
  }
  return false;
}

/// The blocks one view can meet: every block whose cells reach the band (reachesBand) and whose
/// box (the points whose trilinear cell starts in it) projects into the image beyond the near
/// plane, as a mask tree of leaves for the hierarchical DDA (blocks that hold only clamped or
/// unobserved voxels are empty space to the ray), and per tile of kTile x kTile pixels a lower
/// bound of the depth at which a ray can first meet one (the nearest corner of the boxes that
/// project onto the tile; +inf where none does), where the ray's DDA starts. For cameras with
/// lens distortion (rays no longer project linearly) the bound is the near plane everywhere.
class ViewBlocks {
 public:
  static constexpr int kTile = 8;  ///< pixels

  ViewBlocks(const FloatTree& tree, const CameraIntrinsics& k, const RigidTransform& cameraToWorld,
             double voxelSize, double truncation, double minDepth)
      : mCols((k.width + kTile - 1) / kTile), mRows((k.height + kTile - 1) / kTile) {
    std::vector<const FloatLeaf*> leaves;
    leaves.reserve(tree.leafCount());
    tree.getNodes(leaves);
    const bool projects = !k.hasDistortion();
    const float inf = std::numeric_limits<float>::infinity();
    const float clamped = 0.999f * float(truncation);
    struct Partial {
      std::vector<float> near;
      std::vector<Coord> band;
    };
    tbb::enumerable_thread_specific<Partial> partial([&] {
      return Partial{std::vector<float>(std::size_t(mCols) * mRows, inf), {}};
    });
    // Blocks in the camera frame, in voxel units: c = Rcw (p - originIdx).
    const Eigen::Matrix3d rcw = cameraToWorld.rotation().transpose();
    const Eigen::Vector3d originIdx = cameraToWorld.translation() / voxelSize;
    const double zNear = minDepth / voxelSize;
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, leaves.size(), 256),
        [&](const tbb::blocked_range<std::size_t>& r) {
          Partial& mine = partial.local();
          openvdb::tree::ValueAccessor<const FloatTree> acc(tree);
          for (std::size_t l = r.begin(); l < r.end(); ++l) {
            const Coord o = leaves[l]->origin();
            const Eigen::Vector3d lo = rcw * (Eigen::Vector3d(o.x(), o.y(), o.z()) - originIdx);
            double zMin = std::numeric_limits<double>::infinity(), zMax = -zMin;
            double uMin = zMin, uMax = -zMin, vMin = zMin, vMax = -zMin;
            for (int c = 0; c < 8; ++c) {
              const Eigen::Vector3d p =
                  lo + rcw * Eigen::Vector3d((c & 1) * kLeafDim, ((c >> 1) & 1) * kLeafDim,
                                             ((c >> 2) & 1) * kLeafDim);
              zMin = std::min(zMin, p.z());
              zMax = std::max(zMax, p.z());
              if (p.z() > 0.0) {
                const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
                uMin = std::min(uMin, u), uMax = std::max(uMax, u);
                vMin = std::min(vMin, v), vMax = std::max(vMax, v);
              }
            }
            if (zMax < zNear) continue;  // entirely before the near plane
            // In front of the camera the box projects into its corners' hull.
            const bool inFront = projects && zMin > 0.0;
            if (inFront &&
                (uMax < 0.0 || vMax < 0.0 || uMin > k.width - 1 || vMin > k.height - 1)) {
              continue;
            }
            if (!reachesBand(*leaves[l], acc, clamped)) continue;
            mine.band.push_back(o);
            int t0 = 0, t1 = mCols - 1, s0 = 0, s1 = mRows - 1;
            if (inFront) {
              // Clamped before the conversion: corners near the camera plane project far out.
              t0 = int(std::max(uMin, 0.0)) / kTile;
              t1 = int(std::min(uMax, double(k.width - 1))) / kTile;
              s0 = int(std::max(vMin, 0.0)) / kTile;
              s1 = int(std::min(vMax, double(k.height - 1))) / kTile;
            }
            const float zBound =
                projects ? float(std::max(zMin, zNear) * voxelSize) : float(minDepth);
            for (int s = s0; s <= s1; ++s) {
              float* row = mine.near.data() + std::size_t(s) * mCols;
              for (int t = t0; t <= t1; ++t) row[t] = std::min(row[t], zBound);
            }
          }
        });
    mNear.assign(std::size_t(mCols) * mRows, inf);
    for (const Partial& p : partial) {
      for (std::size_t i = 0; i < mNear.size(); ++i) mNear[i] = std::min(mNear[i], p.near[i]);
      for (const Coord& o : p.band) mBand.touchLeaf(o);
    }
  }

  /// The bound of pixel (u, v), metres along the optical axis.
  float near(int u, int v) const { return mNear[std::size_t(v / kTile) * mCols + u / kTile]; }
  /// The blocks that reach the band, as leaves.
  const MaskTree& band() const { return mBand; }

 private:
  int mCols, mRows;
  std::vector<float> mNear;
  MaskTree mBand;
};

/// A hit: camera-frame unit normal facing the camera, and RGB.
struct SurfaceSample {
  Eigen::Vector3f normal, rgb;
};

/// The march of one thread's rays.
class RayMarcher {
 public:
  RayMarcher(const RayCastGrids& g, const MaskTree& band, bool withColor)
      : mReader(g.tsdf, g.weight, g.minWeight),
        mBand(band),
        mVoxel(g.voxelSize),
        mTruncation(g.truncation),
        // Unknown voxels inside blocks are crossed in steps no longer than the band is thick on
        // one side (nor than half a block).
        mUnknownStep(std::min(0.5 * kLeafDim * g.voxelSize, g.truncation)),
        mClamped(0.999f * float(g.truncation)) {
    if (withColor) mColor.emplace(*g.color);
  }

  /// Depth of the first crossing from positive to negative distance along `ray` in
  /// [zStart, zEnd]; nullopt when there is none, or when the ray first meets the negative side
  /// of a band without its positive side (the back of a surface seen only from behind).
  std::optional<double> firstCrossing(const IndexRay& ray, double zStart, double zEnd);

  /// Normal (camera frame, facing along -ray.cam) and colour of the surface at index-space `p`:
  /// central differences of the trilinear field one voxel apart, the cell gradient where a
  /// neighbour is unobserved; the colour of the nearest voxel (0 where it is unobserved).
  /// `rwc`: camera-to-world rotation.
  SurfaceSample surfaceAt(const IndexRay& ray, const Eigen::Vector3d& p,
                          const Eigen::Matrix3d& rwc);

 private:
  bool sample(const IndexRay& ray, double z, float& f) {
    return mReader.distance(ray.origin + ray.dir * z, f);
  }

  /// The next span of `ray` in allocated blocks at or after depth `from` (up to zEnd); nullopt
  /// when the ray meets no further block.
  std::optional<VdbRay::TimeSpan> nextSpan(const IndexRay& ray, double from, double zEnd) {
    VdbRay r(openvdb::Vec3d(ray.origin.x(), ray.origin.y(), ray.origin.z()),
             openvdb::Vec3d(ray.dir.x(), ray.dir.y(), ray.dir.z()), from, zEnd);
    if (!(zEnd > from)) return std::nullopt;
    const VdbRay::TimeSpan span = mHdda.march(r, mBand);
    if (!(span.t0 >= from && span.t1 >= span.t0)) return std::nullopt;
    return span;
  }

  /// The march's step after a sample of distance f > 0 (metres along the ray): three quarters of
  /// it inside the band (the distance is projective, not Euclidean), at least half a voxel; the
  /// truncation from a clamped sample, which only says that the band has not begun.
  double step(float f) const {
    return f >= mClamped ? mTruncation : std::max(0.5 * mVoxel, 0.75 * double(f));
  }

  double regulaFalsi(const IndexRay& ray, double zPos, float fPos, double zNeg, float fNeg);
  std::optional<double> crossingFromUnknown(const IndexRay& ray, double zStart, double zPrev,
                                            double z, float f);

  TrilinearReader mReader;
  openvdb::tree::ValueAccessor<const MaskTree> mBand;
  std::optional<openvdb::tree::ValueAccessor<const ColorTree>> mColor;
  BlockHdda mHdda;
  double mVoxel, mTruncation, mUnknownStep;
  float mClamped;  ///< distances at or above this are clamped to the truncation
};

std::optional<double> RayMarcher::firstCrossing(const IndexRay& ray, double zStart, double zEnd) {
  double z = zStart, zPrev = z;
  float fPrev = 0.0f;
  bool prevValid = false;
  double spanEnd = -std::numeric_limits<double>::infinity();  // the ray is in blocks up to here
  while (z <= zEnd) {
    if (z > spanEnd) {
      const std::optional<VdbRay::TimeSpan> span = nextSpan(ray, z, zEnd);
      if (!span) return std::nullopt;
      if (span->t0 > z) {  // z is in empty space: jump to the next block
        prevValid = false;
        zPrev = z;
        z = span->t0;
      }
      spanEnd = span->t1;
    }
    float f = 0.0f;
    if (!sample(ray, z, f)) {
      prevValid = false;
      zPrev = z;
      z += mUnknownStep / ray.norm;
      continue;
    }
    if (f < 0.0f) {
      // A crossing, or the back of a surface seen only from behind.
      if (prevValid && fPrev > 0.0f) return regulaFalsi(ray, zPrev, fPrev, z, f);
      return crossingFromUnknown(ray, zStart, zPrev, z, f);
    }
    prevValid = true;
    fPrev = f;
    zPrev = z;
    z += step(f) / ray.norm;
  }
  return std::nullopt;
}

/// Regula falsi on the bracket [zPos, zNeg] of a crossing (distances fPos > 0 > fNeg): the
/// clamped far side makes one linear step inaccurate.
double RayMarcher::regulaFalsi(const IndexRay& ray, double zPos, float fPos, double zNeg,
                               float fNeg) {
  for (int it = 0; it < 3; ++it) {
    const double zm = zPos + (zNeg - zPos) * fPos / (fPos - fNeg);
    float fm = 0.0f;
    if (!sample(ray, zm, fm)) break;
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

/// The ray stepped from unknown space (last unknown sample at `zPrev`) onto the negative side of
/// a band at (z, f): walks back in half voxels to its positive side, if it has one, and refines
/// the crossing there. Nullopt for the back of a surface seen only from behind.
std::optional<double> RayMarcher::crossingFromUnknown(const IndexRay& ray, double zStart,
                                                      double zPrev, double z, float f) {
  const double halfVoxelZ = 0.5 * mVoxel / ray.norm;
  for (double zz = z - halfVoxelZ; zz >= zStart && zz > zPrev - halfVoxelZ; zz -= halfVoxelZ) {
    float g = 0.0f;
    if (!sample(ray, zz, g)) break;
    if (g > 0.0f) return regulaFalsi(ray, zz, g, z, f);
    z = zz;
    f = g;
  }
  return std::nullopt;
}

SurfaceSample RayMarcher::surfaceAt(const IndexRay& ray, const Eigen::Vector3d& p,
                                    const Eigen::Matrix3d& rwc) {
  SurfaceSample s{Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero()};
  float f = 0.0f, fp[3], fm[3];
  Eigen::Vector3f grad;
  bool central = true;
  for (int a = 0; a < 3 && central; ++a) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[a] = 1.0;
    central = mReader.distance(p + d, fp[a]) && mReader.distance(p - d, fm[a]);
  }
  if (central) {
    grad = Eigen::Vector3f(fp[0] - fm[0], fp[1] - fm[1], fp[2] - fm[2]);
  } else if (!mReader.distance(p, f, grad)) {
    grad.setZero();  // the refined point can sit in a cell the march did not sample
  }
  s.normal = rwc.transpose().cast<float>() * grad;
  if (s.normal.norm() > 0.0f) s.normal.normalize();
  if (s.normal.dot(ray.cam.cast<float>()) > 0.0f) s.normal = -s.normal;
  openvdb::Vec3s rgb(0.0f);
  const Coord nearest(floorToInt(p.x() + 0.5), floorToInt(p.y() + 0.5), floorToInt(p.z() + 0.5));
  if (mColor && mColor->probeValue(nearest, rgb))
    s.rgb = Eigen::Vector3f(rgb.x(), rgb.y(), rgb.z());
  return s;
}

}  // namespace

RayCastResult rayCast(const RayCastGrids& g, const CameraIntrinsics& k,
                      const RigidTransform& cameraToWorld, const RayCastOptions& ro) {
  const bool wantColor = ro.color && g.color;
  RayCastResult out;
  out.depth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  out.normals = cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar::all(0));
  if (wantColor) out.color = cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar::all(0));
  const Eigen::Matrix3d rwc = cameraToWorld.rotation();
  const Eigen::Vector3d originIdx = cameraToWorld.translation() / g.voxelSize;
  const ViewBlocks blocks(g.tsdf, k, cameraToWorld, g.voxelSize, g.truncation, ro.minDepth);
  tbb::parallel_for(tbb::blocked_range<int>(0, k.height, 4), [&](const tbb::blocked_range<int>& r) {
    RayMarcher marcher(g, blocks.band(), wantColor);
    for (int v = r.begin(); v < r.end(); ++v) {
      auto* depth = out.depth.ptr<float>(v);
      auto* normals = out.normals.ptr<cv::Vec3f>(v);
      for (int u = 0; u < k.width; ++u) {
        IndexRay ray;
        ray.cam = k.backproject(u, v, 1.0);  // z = 1
        ray.norm = ray.cam.norm();
        ray.origin = originIdx;
        ray.dir = rwc * ray.cam / g.voxelSize;  // index units per unit z
        const double zNear = blocks.near(u, v);
        if (!(zNear <= ro.maxDepth)) continue;  // no block projects here
        const auto span = clipToIndexRange(ray, zNear, ro.maxDepth);
        if (!span) continue;
        const std::optional<double> zHit = marcher.firstCrossing(ray, span->first, span->second);
        if (!zHit) continue;
        const SurfaceSample s = marcher.surfaceAt(ray, ray.origin + ray.dir * *zHit, rwc);
        depth[u] = float(*zHit);
        normals[u] = cv::Vec3f(s.normal.x(), s.normal.y(), s.normal.z());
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

}  // namespace geomr::tsdf
