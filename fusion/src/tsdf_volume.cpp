#include "geomr/fusion/tsdf_volume.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <Eigen/Geometry>

#include "geomr/core/atomic_file.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/stopwatch.hpp"
#include "marching_cubes_tables.hpp"
#include "tsdf_integration.hpp"

namespace geomr {

namespace {

using tsdf::ColorLeaf;
using tsdf::Coord;
using tsdf::FloatLeaf;
using tsdf::floorToInt;
using tsdf::kLeafDim;
using tsdf::kMaxIndexPoint;
using tsdf::MaskTree;
using tsdf::withinRange;

void initOpenVdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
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
  // 0.1 mm is finer than any depth sensor resolves (and OpenVDB's transform needs the cube of
  // the voxel size well above 1e-15); 10 m voxels hold no indoor or street-scale scene.
  constexpr double kMinVoxel = 1e-4, kMaxVoxel = 10.0;
  if (voxelSize < kMinVoxel || voxelSize > kMaxVoxel) {
    std::ostringstream s;
    s << "voxel size " << voxelSize << " m out of range (expected " << kMinVoxel << " to "
      << kMaxVoxel << " m)";
    fail(s.str());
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
  /// [minDepth, maxDepth] (clipped to the volume's index range): sphere tracing through observed
  /// voxels, steps of `unknownStep` metres (or to the end of an absent block) through unknown
  /// space.
  std::optional<double> firstCrossing(GridReaders& acc, const IndexRay& ray,
                                      const RayCastOptions& ro, double unknownStep) const {
    const auto span = clipToIndexRange(ray, ro.minDepth, ro.maxDepth);
    if (!span) return std::nullopt;
    const auto [zStart, zEnd] = *span;
    const double voxel = options.voxelSize;
    double z = zStart, zPrev = z;
    float fPrev = 0.0f;
    bool prevValid = false;
    while (z <= zEnd) {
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
        return crossingFromUnknown(acc, ray, zStart, zPrev, z, f);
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

  tsdf::Integrator integrator;  // integrate(): its stages and per-frame tables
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
  const tsdf::IntegrationTarget target{m.tsdf->tree(), m.weight->tree(),
                                       m.color ? &m.color->tree() : nullptr, m.dirtyBlocks};
  IntegrationStats stats = m.integrator.integrate(target, o, depth, k, cameraToWorld, color);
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
  if (!withinRange(p, kMaxIndexPoint)) return std::nullopt;  // never observed, not an int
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
  const Eigen::Vector3d p = world / mImpl->options.voxelSize;
  if (!withinRange(p, kMaxIndexPoint)) return std::nullopt;  // never observed, not an int
  if (!mImpl->trilinear(tAcc, wAcc, static_cast<ColorAcc*>(nullptr), p, f, nullptr, nullptr)) {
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
  openvdb::GridPtrVec grids{mImpl->tsdf, mImpl->weight};
  if (mImpl->color) grids.push_back(mImpl->color);
  // Serialised in memory, then written through writeFileAtomic()'s checked writes: io::File
  // does not report a short write (a full disk left a truncated file and exit 0).
  std::ostringstream bytes(std::ios::binary);
  try {
    openvdb::io::Stream(bytes).write(grids);
  } catch (const openvdb::Exception& e) {
    throw InputError("cannot write VDB '" + path + "': " + e.what());
  }
  writeFileAtomic(path, bytes.str());
}

}  // namespace geomr
