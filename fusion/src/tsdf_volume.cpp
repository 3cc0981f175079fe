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
#include "tsdf_raycast.hpp"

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

  /// Records that the voxels of the block at `origin` (voxel coordinates) changed. extractMesh()
  /// re-meshes it and the 7 blocks whose cubes reach into it (those at -x, -y, -z).
  void markDirty(const Coord& origin) {
    dirtyBlocks.setValueOn(Coord(origin.x() >> 3, origin.y() >> 3, origin.z() >> 3));
  }

  MeshChunk meshBlock(const Coord& origin) const;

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
  const Eigen::Vector3d p = world / mImpl->options.voxelSize;
  if (!withinRange(p, kMaxIndexPoint)) return std::nullopt;  // never observed, not an int
  tsdf::TrilinearReader reader(mImpl->tsdf->tree(), mImpl->weight->tree(), mImpl->minWeight());
  float f = 0.0f;
  if (!reader.distance(p, f)) return std::nullopt;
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
  const tsdf::RayCastGrids grids{
      m.tsdf->tree(),      m.weight->tree(),     m.color ? &m.color->tree() : nullptr,
      m.options.voxelSize, m.options.truncation, m.options.minWeight};
  return tsdf::rayCast(grids, k, cameraToWorld, ro);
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
