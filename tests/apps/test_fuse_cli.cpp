// `geomr fuse` end to end on the bundled 7-Scenes frames: a valid PLY, OBJ or GLB (read back by
// GeoMR and, where installed, by Open3D), a stats JSON that agrees with it, and one-line errors
// for unusable input.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <unordered_map>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "geomr/mesh/mesh.hpp"
#include "geomr/mesh/ply.hpp"
#include "geomr/sources/frame_source.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {
namespace fs = std::filesystem;
using test::runCli;
using ::testing::HasSubstr;

TEST(CliFuse, BundledFramesGiveAColouredMeshAndStats) {
  test::TempDir dir;
  const auto r = runCli({"fuse", test::sevenScenesDir(), "--out", dir / "mesh.ply", "--stats",
                         dir / "stats.json", "--voxel", "0.02", "--frames", "0:8", "-q"});
  ASSERT_EQ(r.exitCode, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << "--quiet: " << r.err;
  const Mesh mesh = readPly(dir / "mesh.ply");
  ASSERT_GT(mesh.triangleCount(), 5000u);
  ASSERT_TRUE(mesh.hasColors());
  // The kitchen seen by the first 8 frames lies within 4.5 m (max depth 4 m) of their cameras,
  // all within a few decimetres of each other.
  const Eigen::Vector3f camera0 =
      readTransformFile(test::sevenScenesDir() + "/" + test::frameName(0, "pose.txt"))
          .translation()
          .cast<float>();
  for (const auto& v : mesh.positions) ASSERT_LT((v - camera0).norm(), 4.5f);

  std::ifstream in(dir / "stats.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 8);
  EXPECT_EQ(s["depth"], "raw");
  EXPECT_DOUBLE_EQ(s["voxel_size_m"].get<double>(), 0.02);
  EXPECT_DOUBLE_EQ(s["truncation_m"].get<double>(), 0.08);  // 4 voxels by default
  EXPECT_EQ(s["mesh"]["triangles"], mesh.triangleCount());
  EXPECT_EQ(s["mesh"]["vertices"], mesh.positions.size());
  EXPECT_GT(s["ms_per_frame"]["integrate"].get<double>(), 0.0);
  EXPECT_GT(s["memory"]["active_voxels"].get<double>(), 0.0);
  EXPECT_GT(s["memory"]["grid_bytes"].get<double>(),
            4.0 * s["memory"]["active_voxels"].get<double>());
  EXPECT_GE(s["memory"]["peak_rss_bytes"].get<double>(), s["memory"]["grid_bytes"].get<double>());
  // Atomic writes leave no temporary files behind.
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 2u);
}

TEST(CliFuse, ErrorsAreOneLine) {
  test::TempDir dir;
  // Input errors exit 1, out-of-range options are usage errors (exit 2, issue 18 item 8).
  auto expectError = [&](std::vector<std::string> args, int code, const std::string& needle) {
    const auto r = runCli(args);
    EXPECT_EQ(r.exitCode, code) << r.err;
    EXPECT_THAT(r.err, HasSubstr(needle));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir / "m.ply"));
  };
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--voxel", "-0.01"}, 2,
              "--voxel: -0.01 is out of range (expected 0.0001 to 10 m)");
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--trunc", "0.001"}, 2,
              "truncation");
  // An OpenNI2 recording has no poses to be given.
  expectError({"fuse", test::dataPath("rgbd/oni/kinect-v1-12frames.oni"), "--out", dir / "m.ply",
               "--poses", "given"},
              1, "has no camera poses; use --poses estimate or --trajectory FILE");
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--frames", "20:30"}, 1,
              "out of range");
  // Output paths are checked before fusing (issue 20 item 4): a --stats or --vdb that cannot be
  // written used to fail after the mesh was written, leaving it behind.
  expectError(
      {"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--stats", dir / "no/such/s.json"},
      1,
      "--stats '" + (dir / "no/such/s.json") + "': folder '" + (dir / "no/such") +
          "' does not exist");
  expectError({"fuse", test::sevenScenesDir(), "--out", dir / "m.ply", "--vdb", dir.path()}, 1,
              "--vdb '" + dir.path().string() + "' is a folder; expected a file name");
}

TEST(CliFuse, BadPoseStopsUnlessSkipped) {
  test::TempDir dir;
  test::copySevenScenes(dir / "seq", 3);
  test::writeText(dir / ("seq/" + test::frameName(1, "pose.txt")),
                  "1 0 0 0\n0 1 0 0\n0 0 1 nan\n0 0 0 1\n");
  const auto stop = runCli({"fuse", dir / "seq", "--out", dir / "m.ply", "--voxel", "0.03"});
  EXPECT_EQ(stop.exitCode, 1);
  EXPECT_THAT(stop.err, HasSubstr("frame 1"));
  const auto skip = runCli({"fuse", dir / "seq", "--out", dir / "m.ply", "--voxel", "0.03",
                            "--skip-bad-frames", "--stats", dir / "s.json"});
  ASSERT_EQ(skip.exitCode, 0) << skip.err;
  std::ifstream in(dir / "s.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  EXPECT_EQ(s["frames"], 2);
  EXPECT_EQ(s["frames_skipped"], 1);
}

/// Fuses the first 3 bundled 7-Scenes frames at 3 cm into `out`; the mesh's stats JSON.
nlohmann::json fuseTo(const test::TempDir& dir, const std::string& out) {
  const auto r = runCli({"fuse", test::sevenScenesDir(), "--out", dir / out, "--frames", "0:3",
                         "--voxel", "0.03", "--stats", dir / (out + ".json"), "-q"});
  EXPECT_EQ(r.exitCode, 0) << r.err;
  std::ifstream in(dir / (out + ".json"));
  return nlohmann::json::parse(in);
}

/// Position of corner `c` of triangle `t`.
Eigen::Vector3f corner(const Mesh& m, std::size_t t, int c) {
  return m.positions[m.triangle(t)[static_cast<std::size_t>(c)]];
}

/// Checks what every written mesh must have: unit normals that agree with the winding (the
/// face normal (b - a) x (c - a) and the corners' normals on the same side) and face the
/// cameras that saw the surface: the 3 frames' cameras lie within a few centimetres of
/// camera 0, and every surface they saw is in front of them, so n . (camera0 - v) > 0 for all but
/// a few grazing vertices.
void expectConsistentNormals(const Mesh& m, const std::string& what) {
  ASSERT_TRUE(m.hasNormals()) << what;
  const Eigen::Vector3f camera0 =
      readTransformFile(test::sevenScenesDir() + "/" + test::frameName(0, "pose.txt"))
          .translation()
          .cast<float>();
  std::size_t facing = 0;
  for (std::size_t i = 0; i < m.positions.size(); ++i) {
    ASSERT_NEAR(m.normals[i].norm(), 1.0f, 1e-5f) << what << " vertex " << i;
    if (m.normals[i].dot(camera0 - m.positions[i]) > 0.0f) ++facing;
  }
  EXPECT_GT(static_cast<double>(facing), 0.95 * static_cast<double>(m.positions.size())) << what;
  std::size_t agree = 0;
  for (std::size_t t = 0; t < m.triangleCount(); ++t) {
    const Eigen::Vector3f face =
        (corner(m, t, 1) - corner(m, t, 0)).cross(corner(m, t, 2) - corner(m, t, 0));
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    for (const std::uint32_t v : m.triangle(t)) n += m.normals[v];
    if (face.dot(n) > 0.0f) ++agree;
  }
  EXPECT_GT(static_cast<double>(agree), 0.999 * static_cast<double>(m.triangleCount())) << what;
}

/// Expects `b` to hold the triangles of `a` (corner positions within 1 um, the files store
/// floats), in the same order, whatever the vertex order.
void expectSameTriangles(const Mesh& a, const Mesh& b, const std::string& what) {
  ASSERT_EQ(a.triangleCount(), b.triangleCount()) << what;
  for (std::size_t t = 0; t < a.triangleCount(); ++t) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_LT((corner(a, t, c) - corner(b, t, c)).norm(), 1e-6f) << what << " triangle " << t;
    }
  }
}

/// What Open3D (an independent reader) finds in a mesh file, or null when /usr/bin/python3 has
/// no open3d: vertex and triangle counts, whether it read normals and colours, the largest
/// |length - 1| of the normals and the fraction of triangles whose winding agrees with them.
nlohmann::json readWithOpen3d(const test::TempDir& dir, const std::string& file) {
  if (std::system("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1") != 0) return nullptr;
  test::writeText(dir / "o3d.py", R"(import json, sys
import numpy as np
import open3d as o3d
m = o3d.io.read_triangle_mesh(sys.argv[1])
v, t, n = np.asarray(m.vertices), np.asarray(m.triangles), np.asarray(m.vertex_normals)
out = {"vertices": len(v), "triangles": len(t), "normals": m.has_vertex_normals(),
       "colors": m.has_vertex_colors()}
if m.has_vertex_normals() and len(t):
    out["normal_length_error"] = float(np.max(np.abs(np.linalg.norm(n, axis=1) - 1)))
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    out["winding_agrees"] = float(np.mean(
        np.einsum("ij,ij->i", face, n[t[:, 0]] + n[t[:, 1]] + n[t[:, 2]]) > 0))
print(json.dumps(out))
)");
  const std::string command = "/usr/bin/python3 '" + dir / "o3d.py" + "' '" + file + "' >'" +
                              dir / "o3d.json" + "' 2>/dev/null";
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
  std::ifstream in(dir / "o3d.json");
  return nlohmann::json::parse(in);
}

void expectOpen3dAgrees(const test::TempDir& dir, const std::string& file, const Mesh& mesh) {
  const nlohmann::json o = readWithOpen3d(dir, file);
  if (o.is_null()) {
    std::cout << "[  NOTE    ] open3d is not installed for /usr/bin/python3: " << file
              << " checked by GeoMR's reader only\n";
    return;
  }
  EXPECT_EQ(o["vertices"], mesh.positions.size()) << file;
  EXPECT_EQ(o["triangles"], mesh.triangleCount()) << file;
  EXPECT_EQ(o["normals"], true) << file;
  EXPECT_EQ(o["colors"], true) << file;
  EXPECT_LT(o["normal_length_error"].get<double>(), 1e-5) << file;
  EXPECT_GT(o["winding_agrees"].get<double>(), 0.999) << file;
}

TEST(CliFuse, PlyHasColoursAndNormalsAndAHeaderOthersRead) {
  test::TempDir dir;
  const nlohmann::json stats = fuseTo(dir, "m.ply");
  const Mesh mesh = readPly(dir / "m.ply");
  ASSERT_GT(mesh.triangleCount(), 1000u);
  EXPECT_EQ(stats["mesh"]["vertices"], mesh.positions.size());
  EXPECT_EQ(stats["mesh"]["triangles"], mesh.triangleCount());
  EXPECT_TRUE(mesh.hasColors());
  expectConsistentNormals(mesh, "m.ply");
  // The header as the PLY format defines it, read here without GeoMR's reader.
  std::ifstream in(dir / "m.ply", std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_THAT(header, ::testing::StartsWith("ply\nformat binary_little_endian 1.0\n"));
  std::ostringstream expected;
  expected << "element vertex " << mesh.positions.size()
           << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\n"
              "property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n"
              "property uchar blue\nelement face "
           << mesh.triangleCount() << "\nproperty list uchar uint vertex_indices\n";
  EXPECT_THAT(header, HasSubstr(expected.str()));
  // 12 + 12 + 3 bytes per vertex, 13 per triangle after the header.
  const auto body = fs::file_size(dir / "m.ply") - static_cast<std::uintmax_t>(in.tellg());
  EXPECT_EQ(body, 27 * mesh.positions.size() + 13 * mesh.triangleCount());
  expectOpen3dAgrees(dir, dir / "m.ply", mesh);
}

TEST(CliFuse, ObjAndGlbHoldTheSameMesh) {
  test::TempDir dir;
  fuseTo(dir, "m.ply");
  const Mesh ply = readPly(dir / "m.ply");
  for (const std::string name : {"m.obj", "m.GLB"}) {
    const nlohmann::json stats = fuseTo(dir, name);
    EXPECT_EQ(stats["mesh"]["path"], dir / name);
    EXPECT_EQ(stats["mesh"]["vertices"], ply.positions.size()) << name;
    EXPECT_EQ(stats["mesh"]["triangles"], ply.triangleCount()) << name;
    const Mesh mesh = loadMesh(dir / name);  // GeoMR's OBJ and glTF readers
    EXPECT_EQ(mesh.positions.size(), ply.positions.size()) << name;
    expectSameTriangles(ply, mesh, name);
    expectConsistentNormals(mesh, name);
    expectOpen3dAgrees(dir, dir / name, ply);
  }
  // The OBJ is text a person can read: the comment, then colours after each position.
  std::ifstream in(dir / "m.obj");
  std::string first, second;
  std::getline(in, first);
  std::getline(in, second);
  EXPECT_EQ(first, "# GeoMR TSDF mesh, metres, world frame");
  std::istringstream v(second);
  std::string tag;
  double x[6];
  v >> tag >> x[0] >> x[1] >> x[2] >> x[3] >> x[4] >> x[5];
  EXPECT_EQ(tag, "v");
  for (int c = 3; c < 6; ++c) EXPECT_TRUE(x[c] >= 0.0 && x[c] <= 1.0) << second;
}

TEST(CliFuse, UnknownMeshExtensionIsAUsageError) {
  test::TempDir dir;
  for (const std::string name : {"m.stl", "m", "m.gltf"}) {
    const auto r = runCli({"fuse", test::sevenScenesDir(), "--out", dir / name});
    EXPECT_EQ(r.exitCode, 2) << name << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr("--out"));
    EXPECT_THAT(r.err, HasSubstr("expected .ply, .obj or .glb"));
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(CliFuse, StatsCarryTheVersionAndCommandLine) {
  test::TempDir dir;
  const nlohmann::json stats = fuseTo(dir, "m.ply");
  EXPECT_THAT(runCli({"--version"}).out, HasSubstr(stats["geomr_version"].get<std::string>()));
  EXPECT_THAT(stats["command_line"].get<std::string>(),
              HasSubstr(" fuse " + test::sevenScenesDir() + " --out " + dir / "m.ply"));
}

/// Mean distance (metres) from the vertices of `a` to the surface of `b`, each vertex measured
/// along the normal of b's nearest vertex (point-to-plane, so that two samplings of one surface
/// come out near 0); vertices farther than 5 cm from every vertex of b are not counted and
/// `unmatched` gets their share.
double meanPointToPlane(const Mesh& a, const Mesh& b, double& unmatched) {
  constexpr float kCell = 0.05f;
  std::unordered_map<std::int64_t, std::vector<std::size_t>> grid;
  auto key = [&](int x, int y, int z) {
    return (static_cast<std::int64_t>(x) * 73856093) ^ (static_cast<std::int64_t>(y) * 19349663) ^
           (static_cast<std::int64_t>(z) * 83492791);
  };
  auto cell = [&](const Eigen::Vector3f& p) {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / kCell)),
                           static_cast<int>(std::floor(p.y() / kCell)),
                           static_cast<int>(std::floor(p.z() / kCell)));
  };
  for (std::size_t i = 0; i < b.positions.size(); ++i) {
    const Eigen::Vector3i c = cell(b.positions[i]);
    grid[key(c.x(), c.y(), c.z())].push_back(i);
  }
  double sum = 0.0;
  std::size_t matched = 0;
  for (const Eigen::Vector3f& p : a.positions) {
    const Eigen::Vector3i c = cell(p);
    float best = kCell * kCell;
    std::size_t nearest = b.positions.size();
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(key(c.x() + dx, c.y() + dy, c.z() + dz));
          if (it == grid.end()) continue;
          for (std::size_t j : it->second) {
            const float d2 = (b.positions[j] - p).squaredNorm();
            if (d2 < best) best = d2, nearest = j;
          }
        }
    if (nearest == b.positions.size()) continue;
    sum += std::abs(b.normals[nearest].dot(p - b.positions[nearest]));
    ++matched;
  }
  unmatched = 1.0 - static_cast<double>(matched) / static_cast<double>(a.positions.size());
  return matched ? sum / static_cast<double>(matched) : 1.0;
}

TEST(CliFuse, EstimatedPosesFuseARecordingAndMatchTheGivenOnes) {
  test::TempDir dir;
  // The .oni recording has no poses: fuse tracks it (the default for sources without poses).
  const auto oni = runCli({"fuse", test::dataPath("rgbd/oni/kinect-v1-12frames.oni"), "--out",
                           dir / "oni.ply", "--stats", dir / "oni.json", "--quiet"});
  ASSERT_EQ(oni.exitCode, 0) << oni.err;
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(dir / "oni.json"));
  EXPECT_EQ(stats["poses"], "estimate");
  EXPECT_EQ(stats["lost_frames"].size(), 0u);
  EXPECT_EQ(stats["frames"], 12);
  EXPECT_GT(readPly(dir / "oni.ply").triangleCount(), 10000u);
  // The bundled kitchen frames with estimated poses (the world frame is the first frame's given
  // pose) give the surface of the given poses: within 3 mm on average, 1 cm voxels.
  for (const char* poses : {"given", "estimate"}) {
    const auto r = runCli({"fuse", test::sevenScenesDir(), "--out",
                           dir / (std::string(poses) + ".ply"), "--poses", poses, "--quiet"});
    ASSERT_EQ(r.exitCode, 0) << r.err;
  }
  double unmatched = 0.0;
  const double mean =
      meanPointToPlane(readPly(dir / "estimate.ply"), readPly(dir / "given.ply"), unmatched);
  EXPECT_LT(mean, 0.003) << "metres";
  EXPECT_LT(unmatched, 0.05);
}

}  // namespace
}  // namespace geomr
