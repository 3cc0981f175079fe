// The one mesh type and its files: PLY read and written against the format (Paul Bourke's PLY
// description; the header `geomr fuse` output and the Open3D scripts rely on), hand-written ASCII
// and big-endian files with known values, malformed files, and loadMesh() for OBJ, PLY and glTF.

#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <Eigen/Core>

#include "geomr/core/error.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/mesh/ply.hpp"
#include "test_support.hpp"

namespace geomr {
namespace {

using test::inputErrorOf;
using ::testing::HasSubstr;

std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// Appends `value` in big-endian byte order (the reverse of this little-endian host's order).
template <typename T>
void putBigEndian(std::string& out, T value) {
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) out.push_back(b[sizeof(T) - 1 - i]);
}

/// A unit square in z = 0 with every attribute: normals +z, uvs and colours per corner.
Mesh attributedSquare() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.normals.assign(4, Eigen::Vector3f(0, 0, 1));
  m.uvs = {{0.0f, 1.0f}, {1.0f, 1.0f}, {1.0f, 0.25f}, {0.5f, 0.0f}};
  m.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {7, 8, 9}};
  m.indices = {0, 1, 2, 0, 2, 3};
  return m;
}

// --- writing and round trips --------------------------------------------------------------------

TEST(MeshPly, RoundTrip) {
  test::TempDir dir;
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0.5f}};
  m.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}};
  m.indices = {0, 1, 2};
  writePly(dir / "m.ply", m);
  const Mesh r = readPly(dir / "m.ply");
  EXPECT_EQ(r.positions, m.positions);
  EXPECT_EQ(r.colors, m.colors);
  EXPECT_EQ(r.indices, m.indices);
  m.indices = {0, 1, 3};
  EXPECT_THROW(writePly(dir / "bad.ply", m), PreconditionError);
  test::writeText(dir / "text.ply", "ply\nformat ascii 1.0\nend_header\n");
  EXPECT_THROW(readPly(dir / "text.ply"), InputError);
}

TEST(MeshPly, RoundTripKeepsNormalsUvsAndColours) {
  test::TempDir dir;
  const Mesh m = attributedSquare();
  writePly(dir / "m.ply", m);
  const Mesh r = readPly(dir / "m.ply");
  // Binary float32: every value comes back bit for bit (the uvs are dyadic, so 1 - v is exact).
  EXPECT_EQ(r.positions, m.positions);
  EXPECT_EQ(r.normals, m.normals);
  EXPECT_EQ(r.uvs, m.uvs);
  EXPECT_EQ(r.colors, m.colors);
  EXPECT_EQ(r.indices, m.indices);
  EXPECT_TRUE(r.baseColorMap.empty());
}

TEST(MeshPly, FusedMeshHasTheLayoutScriptsRead) {
  // `geomr fuse` output, read by tools/bench_fusion (Open3D): float x y z, uchar red green blue,
  // faces as a uchar count and uint indices, binary little-endian, nothing else per vertex.
  test::TempDir dir;
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
  m.colors = {{10, 20, 30}, {40, 50, 60}, {70, 80, 90}};
  m.indices = {0, 1, 2};
  writePly(dir / "m.ply", m, "GeoMR TSDF mesh, metres, world frame");
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment GeoMR TSDF mesh, metres, world frame\n"
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
      "property list uchar uint vertex_indices\nend_header\n";
  const std::string bytes = readBytes(dir / "m.ply");
  ASSERT_EQ(bytes.size(), header.size() + 3 * (3 * 4 + 3) + (1 + 3 * 4));
  EXPECT_EQ(bytes.substr(0, header.size()), header);
  // Vertex 2: y = 2.0f is 0x40000000 (IEEE 754), little-endian; then its colour.
  const std::size_t v2 = header.size() + 2 * 15;
  EXPECT_EQ(bytes.substr(v2 + 4, 4), std::string("\x00\x00\x00\x40", 4));
  EXPECT_EQ(bytes.substr(v2 + 12, 3), std::string("\x46\x50\x5a", 3));
  // The face: count 3, then indices 0 1 2 as little-endian uint32.
  EXPECT_EQ(bytes.substr(v2 + 15),
            std::string("\x03\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00", 13));
}

TEST(MeshPly, InconsistentMeshesAreNotWritten) {
  test::TempDir dir;
  Mesh m = attributedSquare();
  m.colors.pop_back();  // 3 colours for 4 vertices
  EXPECT_THROW(writePly(dir / "m.ply", m), PreconditionError);
  m = attributedSquare();
  m.indices.push_back(0);  // not a multiple of 3
  EXPECT_THROW(writePly(dir / "m.ply", m), PreconditionError);
  m = attributedSquare();
  m.positions[1].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(writePly(dir / "m.ply", m), PreconditionError);
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

// --- hand-written files
// ---------------------------------------------------------------------------

TEST(MeshPly, AsciiWithNormalsUvsColoursPolygonsAndOtherElements) {
  test::TempDir dir;
  // A unit square as one quad (fanned into 2 triangles) and a triangle on top of it; an "edge"
  // element between them and a per-face property the reader skips; CRLF line ends.
  test::writeText(dir / "a.ply",
                  "ply\r\nformat ascii 1.0\r\ncomment hand-written\r\nelement vertex 5\r\n"
                  "property float x\r\nproperty float y\r\nproperty float z\r\n"
                  "property float nx\r\nproperty float ny\r\nproperty float nz\r\n"
                  "property float u\r\nproperty float v\r\nproperty int quality\r\n"
                  "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
                  "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
                  "element face 2\r\nproperty uchar flags\r\n"
                  "property list uchar int vertex_indices\r\nend_header\r\n"
                  "0 0 0  0 0 1  0 0     -4  255 0 0\r\n"
                  "1 0 0  0 0 1  1 0     5   0 255 0\r\n"
                  "1 1 0  0 0 1  1 1     6   0 0 255\r\n"
                  "0 1 0  0 0 1  0 1     7   1 2 3\r\n"
                  "0.5 1.5 0.25  0 0.6 0.8  0.5 0.75  8  9 10 11\r\n"
                  "0 1\r\n"
                  "0 4 0 1 2 3\r\n"
                  "1 3 3 2 4\r\n");
  const Mesh m = readPly(dir / "a.ply");
  ASSERT_EQ(m.positions.size(), 5u);
  EXPECT_EQ(m.positions[4], Eigen::Vector3f(0.5f, 1.5f, 0.25f));
  ASSERT_TRUE(m.hasNormals());
  EXPECT_EQ(m.normals[0], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(m.normals[4], Eigen::Vector3f(0, 0.6f, 0.8f));
  // PLY's v runs up the texture, GeoMR's rows down: stored as 1 - v.
  ASSERT_TRUE(m.hasUvs());
  EXPECT_EQ(m.uvs[1], Eigen::Vector2f(1.0f, 1.0f));
  EXPECT_EQ(m.uvs[2], Eigen::Vector2f(1.0f, 0.0f));
  EXPECT_EQ(m.uvs[4], Eigen::Vector2f(0.5f, 0.25f));
  ASSERT_TRUE(m.hasColors());
  EXPECT_EQ(m.colors[0], (std::array<std::uint8_t, 3>{255, 0, 0}));
  EXPECT_EQ(m.colors[4], (std::array<std::uint8_t, 3>{9, 10, 11}));
  // The quad 0 1 2 3 as the fan (0 1 2) (0 2 3), then the triangle.
  EXPECT_EQ(m.indices, (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3, 3, 2, 4}));
}

TEST(MeshPly, AllThreeTextureCoordinateNamings) {
  test::TempDir dir;
  for (const auto& [u, v] : {std::pair{"u", "v"}, {"s", "t"}, {"texture_u", "texture_v"}}) {
    test::writeText(dir / "t.ply", std::string("ply\nformat ascii 1.0\nelement vertex 3\n") +
                                       "property float x\nproperty float y\nproperty float z\n" +
                                       "property float " + u + "\nproperty float " + v + "\n" +
                                       "element face 1\nproperty list uchar uint vertex_indices\n"
                                       "end_header\n0 0 0 0.25 0.5\n1 0 0 1 0\n0 1 0 0 1\n"
                                       "3 0 1 2\n");
    const Mesh m = readPly(dir / "t.ply");
    ASSERT_TRUE(m.hasUvs()) << u;
    EXPECT_EQ(m.uvs[0], Eigen::Vector2f(0.25f, 0.5f)) << u;
    EXPECT_EQ(m.uvs[1], Eigen::Vector2f(1.0f, 1.0f)) << u;
    EXPECT_FALSE(m.hasNormals());
    EXPECT_FALSE(m.hasColors());
  }
}

/// A binary file that uses every PLY scalar type, in either byte order; the values it holds are
/// the constants below.
std::string everyScalarTypeFile(bool bigEndian) {
  std::string out = std::string("ply\nformat ") +
                    (bigEndian ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 3\n"
                    "property int x\nproperty short y\nproperty char z\n"
                    "property double nx\nproperty float64 ny\nproperty float32 nz\n"
                    "property float s\nproperty float t\n"
                    "property ushort red\nproperty uint8 green\nproperty float blue\n"
                    "property uint flags\nproperty int16 tag\nproperty uint16 code\n"
                    "element face 1\nproperty int8 material\n"
                    "property list ushort int32 vertex_indices\nend_header\n";
  auto put = [&](auto value) {
    if (bigEndian) {
      putBigEndian(out, value);
    } else {
      char b[sizeof(value)];
      std::memcpy(b, &value, sizeof(value));
      out.append(b, sizeof(value));
    }
  };
  const std::int32_t xs[3] = {2, -1, 70000};
  const std::int16_t ys[3] = {-3, 300, 0};
  const std::int8_t zs[3] = {1, -128, 127};
  const double normals[3][3] = {{0, 0, 1}, {0.6, 0.8, 0}, {-1, 0, 0}};
  const float st[3][2] = {{0.25f, 0.75f}, {1.0f, 0.0f}, {0.5f, 0.5f}};
  const std::uint16_t red[3] = {200, 0, 255};
  const std::uint8_t green[3] = {1, 128, 254};
  const float blue[3] = {1.0f, 0.2f, 0.0f};  // floats: 0..1
  for (int i = 0; i < 3; ++i) {
    put(xs[i]);
    put(ys[i]);
    put(zs[i]);
    put(normals[i][0]);
    put(normals[i][1]);
    put(float(normals[i][2]));
    put(st[i][0]);
    put(st[i][1]);
    put(red[i]);
    put(green[i]);
    put(blue[i]);
    put(std::uint32_t{0xDEADBEEF});
    put(std::int16_t{-7});
    put(std::uint16_t{65535});
  }
  put(std::int8_t{5});
  put(std::uint16_t{3});
  put(std::int32_t{2});
  put(std::int32_t{0});
  put(std::int32_t{1});
  return out;
}

TEST(MeshPly, BinaryOfEitherByteOrderWithEveryScalarType) {
  test::TempDir dir;
  for (bool bigEndian : {true, false}) {
    SCOPED_TRACE(bigEndian ? "big-endian" : "little-endian");
    test::writeText(dir / "b.ply", everyScalarTypeFile(bigEndian));
    const Mesh m = readPly(dir / "b.ply");
    ASSERT_EQ(m.positions.size(), 3u);
    EXPECT_EQ(m.positions[0], Eigen::Vector3f(2, -3, 1));
    EXPECT_EQ(m.positions[1], Eigen::Vector3f(-1, 300, -128));
    EXPECT_EQ(m.positions[2], Eigen::Vector3f(70000, 0, 127));
    ASSERT_TRUE(m.hasNormals());
    EXPECT_EQ(m.normals[1], Eigen::Vector3f(0.6f, 0.8f, 0.0f));
    ASSERT_TRUE(m.hasUvs());
    EXPECT_EQ(m.uvs[0], Eigen::Vector2f(0.25f, 0.25f));  // t = 0.75 -> 1 - t
    EXPECT_EQ(m.uvs[1], Eigen::Vector2f(1.0f, 1.0f));
    ASSERT_TRUE(m.hasColors());
    // Integer channels as they are; float channels 0..1 times 255, rounded: 0.2 -> 51.
    EXPECT_EQ(m.colors[0], (std::array<std::uint8_t, 3>{200, 1, 255}));
    EXPECT_EQ(m.colors[1], (std::array<std::uint8_t, 3>{0, 128, 51}));
    EXPECT_EQ(m.colors[2], (std::array<std::uint8_t, 3>{255, 254, 0}));
    EXPECT_EQ(m.indices, (std::vector<std::uint32_t>{2, 0, 1}));
  }
}

// --- malformed files
// ------------------------------------------------------------------------------

const std::string kAsciiTriangleHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

TEST(MeshPly, IndexOutOfRangeIsAnInputErrorNamingTheFace) {
  test::TempDir dir;
  const std::string path = dir / "i.ply";
  test::writeText(path, kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  const std::string what = inputErrorOf([&] { readPly(path); });
  EXPECT_THAT(what, HasSubstr(path));
  EXPECT_THAT(what, HasSubstr("face 0 of 1"));
  EXPECT_THAT(what, HasSubstr("indexes vertex 3 of 3"));
  test::writeText(path, kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  EXPECT_THAT(inputErrorOf([&] { readPly(path); }), HasSubstr("indexes vertex -1"));
}

TEST(MeshPly, TruncatedFilesAreInputErrors) {
  test::TempDir dir;
  writePly(dir / "full.ply", attributedSquare());
  const long size = static_cast<long>(readBytes(dir / "full.ply").size());
  // Cut inside the last face, inside the vertices, and just after the header.
  for (long cut : {size - 1, size - 20, size - 2 * 13 - 4 * 35 + 5}) {
    test::copyBytes(dir / "full.ply", dir / "cut.ply", cut);
    const std::string what = inputErrorOf([&] { readPly(dir / "cut.ply"); });
    EXPECT_THAT(what, HasSubstr(dir / "cut.ply")) << cut;
    EXPECT_THAT(what, HasSubstr("truncated")) << cut;
  }
  // A quad whose last index is cut: its first 3 indices fit the size check, the 4th is missing.
  std::string quad =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty uchar x\n"
      "property uchar y\nproperty uchar z\nelement face 1\n"
      "property list uchar uint vertex_indices\nend_header\n";
  quad.append(12, '\0');
  quad += std::string("\x04\x00\x00\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00\x03\x00", 15);
  test::writeText(dir / "q.ply", quad);
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "q.ply"); }),
              HasSubstr("face 0 of 1: the file ends early (truncated)"));
  // ASCII: the face row is missing, or its polygon lacks a vertex.
  test::writeText(dir / "a.ply", kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "a.ply"); }), HasSubstr("truncated"));
  test::writeText(dir / "a.ply", kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "a.ply"); }),
              HasSubstr("face 0 of 1: the file ends early (truncated)"));
  // A header without its end.
  test::writeText(dir / "h.ply", "ply\nformat ascii 1.0\nelement vertex 3\n");
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "h.ply"); }), HasSubstr("end_header"));
}

TEST(MeshPly, CountsLargerThanTheFileAreRejectedBeforeAllocating) {
  // 10^15 vertices would need petabytes: allocating them first would throw std::bad_alloc.
  test::TempDir dir;
  for (const char* format : {"binary_little_endian", "ascii"}) {
    test::writeText(dir / "c.ply", std::string("ply\nformat ") + format +
                                       " 1.0\nelement vertex 1000000000000000\n"
                                       "property float x\nproperty float y\nproperty float z\n"
                                       "end_header\n0 0 0\n");
    const std::string what = inputErrorOf([&] { readPly(dir / "c.ply"); });
    EXPECT_THAT(what, HasSubstr("declares 1000000000000000 vertex rows")) << format;
  }
  // Faces: each needs a count and 3 indices (13 bytes here); 2 faces do not fit in 20 bytes.
  std::string faces =
      "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
      "property float y\nproperty float z\nelement face 2\n"
      "property list uchar uint vertex_indices\nend_header\n";
  faces.append(20, '\0');
  test::writeText(dir / "f.ply", faces);
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "f.ply"); }), HasSubstr("declares 2 face rows"));
}

TEST(MeshPly, MalformedHeadersAndValuesAreInputErrors) {
  test::TempDir dir;
  const std::string path = dir / "m.ply";
  auto expectError = [&](const std::string& contents, const std::string& needle) {
    test::writeText(path, contents);
    const std::string what = inputErrorOf([&] { readPly(path); });
    EXPECT_THAT(what, HasSubstr(path)) << contents;
    EXPECT_THAT(what, HasSubstr(needle)) << contents;
  };
  EXPECT_THAT(inputErrorOf([&] { readPly(dir / "missing.ply"); }), HasSubstr("does not exist"));
  expectError("PLY\nformat ascii 1.0\nend_header\n", "does not start with the line 'ply'");
  expectError("ply\nformat binary_middle_endian 1.0\nend_header\n", "format");
  expectError("ply\nformat ascii 1.0\nelement vertex -3\nend_header\n", "COUNT");
  expectError("ply\nformat ascii 1.0\nelement vertex 3\nproperty half x\nend_header\n",
              "PLY scalar type");
  expectError("ply\nelement vertex 0\nproperty float x\nend_header\n", "no format line");
  expectError(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "end_header\n0 0\n",
      "no scalar properties x y z");
  expectError(kAsciiTriangleHeader + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n",
              "vertex 1 of 3: its position is not finite");
  expectError(kAsciiTriangleHeader + "0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n",
              "'abc' is not of type float");
  expectError(kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n",
              "'1.5' is not of type int");
  expectError(kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n2 0 1  \n", "a face needs at least 3");
  expectError(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nproperty short red\nproperty short green\n"
      "property short blue\nend_header\n0 0 0 256 0 0\n",
      "outside 0..255");
  expectError(
      "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
      "end_header\n3 0 1 2\n",
      "no vertex element");
}

// --- loadMesh (moved from tests/gbuffer/test_gbuffer.cpp) ------------------------------------

TEST(Mesh, MissingAndMalformedFilesAreInputErrors) {
  EXPECT_THROW(loadMesh("/nonexistent/mesh.obj"), InputError);
  test::TempDir dir;
  test::writeText(dir / "bad.ply",
                  "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                  "end_header\n0\n");
  EXPECT_THROW(loadMesh(dir / "bad.ply"), InputError);
  test::writeText(dir / "mesh.xyz", "1 2 3\n");
  EXPECT_THROW(loadMesh(dir / "mesh.xyz"), InputError);
}

TEST(Mesh, ObjAndPlyTetrahedronLoadAlike) {
  test::TempDir dir;
  test::writeText(dir / "t.obj",
                  "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                  "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  test::writeText(dir / "t.ply",
                  "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
                  "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n");
  const Mesh a = loadMesh(dir / "t.obj"), b = loadMesh(dir / "t.ply");
  EXPECT_EQ(a.triangleCount(), 4u);
  EXPECT_EQ(b.triangleCount(), 4u);
  EXPECT_TRUE(a.bounds().max().isApprox(Eigen::Vector3f(1, 1, 1)));
  EXPECT_TRUE(b.bounds().max().isApprox(Eigen::Vector3f(1, 1, 1)));
}

TEST(Mesh, GltfTriangleWithNodeTranslation) {
  // One triangle (0,0,0), (1,0,0), (0,1,0) in an embedded buffer, its node moved by (0, 0, 2).
  test::TempDir dir;
  test::writeText(dir / "t.gltf", R"({
  "asset": {"version": "2.0"},
  "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [0, 0, 2]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": 44,
    "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                  {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]
})");
  const Mesh m = loadMesh(dir / "t.gltf");
  ASSERT_EQ(m.triangleCount(), 1u);
  EXPECT_TRUE(m.positions[1].isApprox(Eigen::Vector3f(1, 0, 2)));
  // Computed normal of the counter-clockwise triangle: +z.
  EXPECT_TRUE(m.normals[0].isApprox(Eigen::Vector3f(0, 0, 1)));
  test::writeText(dir / "bad.gltf", "{\"asset\": ");
  EXPECT_THROW(loadMesh(dir / "bad.gltf"), InputError);
}

TEST(Mesh, LoadedPlyIsReadyToRender) {
  // A PLY without normals or uvs: loadMesh() computes the face normal of the counter-clockwise
  // triangle in z = 0 (+z) and sets the uvs to 0; file normals come back unit length.
  test::TempDir dir;
  test::writeText(dir / "t.ply", kAsciiTriangleHeader + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  const Mesh m = loadMesh(dir / "t.ply");
  ASSERT_TRUE(m.hasNormals());
  ASSERT_TRUE(m.hasUvs());
  for (const auto& n : m.normals) EXPECT_TRUE(n.isApprox(Eigen::Vector3f(0, 0, 1)));
  for (const auto& t : m.uvs) EXPECT_EQ(t, Eigen::Vector2f::Zero());
  Mesh scaled = attributedSquare();
  for (auto& n : scaled.normals) n *= 3.0f;
  writePly(dir / "s.ply", scaled);
  for (const auto& n : loadMesh(dir / "s.ply").normals) {
    EXPECT_NEAR(n.norm(), 1.0f, 1e-6f);
  }
  // An empty mesh is a valid PLY but nothing to render.
  writePly(dir / "empty.ply", Mesh{});
  EXPECT_EQ(readPly(dir / "empty.ply").positions.size(), 0u);
  EXPECT_THAT(inputErrorOf([&] { loadMesh(dir / "empty.ply"); }), HasSubstr("no triangles"));
}

}  // namespace
}  // namespace geomr
