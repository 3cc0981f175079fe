// Regression tests of issue 20 section A.2: malformed mesh files (scene `mesh:` entries are user
// input) are InputErrors naming the file and the problem, in one line, instead of out-of-bounds
// reads and writes, stack overflows or huge allocations. Each test feeds the input that crashed,
// read out of bounds or allocated before the fix. Legal relative (negative) OBJ indices and deep
// but legal glTF hierarchies load, checked against the positions they name.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstring>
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
using ::testing::Not;

/// Writes `contents` to `path`, loads it with loadMesh() and expects an InputError of one line
/// that names the file and contains `needle`.
void expectLoadError(const std::string& path, const std::string& contents,
                     const std::string& needle) {
  test::writeText(path, contents);
  const std::string what = inputErrorOf([&] { loadMesh(path); });
  EXPECT_THAT(what, HasSubstr(path)) << contents;
  EXPECT_THAT(what, HasSubstr(needle)) << contents;
  EXPECT_THAT(what, Not(HasSubstr("\n"))) << contents;
}

/// Seconds `f` takes.
template <typename F>
double secondsOf(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// --- OBJ ---------------------------------------------------------------------------------------

const std::string kObjTriangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n";

TEST(MalformedObj, VertexIndicesOutOfRange) {
  test::TempDir dir;
  const std::string path = dir / "v.obj";
  // Past the 3 vertices: tinyobjloader's quad triangulation read positions through it unchecked.
  expectLoadError(path, kObjTriangle + "f 1 2 4\n",
                  "line 6: face corner '4' refers to vertex 4, but 3 vertices are defined");
  expectLoadError(path, kObjTriangle + "f 1 2 3 9\n", "refers to vertex 9");
  expectLoadError(path, kObjTriangle + "f 1 2 -4\n", "refers to vertex -4, but 3 vertices");
  expectLoadError(path, kObjTriangle + "f 1 2 -40 3\n", "refers to vertex -40");
  expectLoadError(path, kObjTriangle + "f 0 1 2\n", "refers to vertex 0; OBJ indices start at 1");
  expectLoadError(path, kObjTriangle + "f 1 2 x\n", "face corner 'x' has no vertex index");
  // Relative indices count the vertices above the face's line only.
  expectLoadError(path, "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n",
                  "line 3: face corner '-3' refers to vertex -3, but 2 vertices");
}

TEST(MalformedObj, NormalAndTexcoordIndicesOutOfRange) {
  test::TempDir dir;
  const std::string path = dir / "n.obj";
  expectLoadError(path, kObjTriangle + "f 1//1 2//1 3//2\n",
                  "face corner '3//2' refers to normal 2, but 1 normal is defined");
  // -2 of 1 normal resolved to -1, which tinyobjloader reports as "no normal": silently dropped.
  expectLoadError(path, kObjTriangle + "f 1//-2 2//-2 3//-2\n", "refers to normal -2");
  expectLoadError(path, kObjTriangle + "f 1//0 2//1 3//1\n", "refers to normal 0;");
  expectLoadError(path, kObjTriangle + "f 1/1/1 2/1/1 3/1/7\n", "'3/1/7' refers to normal 7");
  expectLoadError(path, kObjTriangle + "f 1/1 2/1 3/2\n",
                  "'3/2' refers to texture coordinate 2, but 1 texture coordinate is defined");
  expectLoadError(path, kObjTriangle + "f 1/-5 2/1 3/1\n", "refers to texture coordinate -5");
  expectLoadError(path, kObjTriangle + "f 1/0/1 2/1/1 3/1/1\n", "refers to texture coordinate 0;");
  expectLoadError(path, kObjTriangle + "f 1/1/1 2/1/1 3/1/\n", "'3/1/' has no normal index");
}

TEST(MalformedObj, ParserErrorsAreOneLine) {
  // tinyobjloader's own message (a zero index in a line element) spans lines; it is joined.
  test::TempDir dir;
  expectLoadError(dir / "l.obj", "v 0 0 0\nv 1 0 0\nl 0 1\n", "is not a readable OBJ file");
}

TEST(MalformedObj, RelativeIndicesResolveToTheElementsAboveTheFace) {
  // Negative indices count back from the last element defined above the face's line (Wavefront
  // OBJ specification, "Referencing vertex data"): -1 is the latest.
  test::TempDir dir;
  test::writeText(dir / "r.obj",
                  "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0.25 0.75\nvn 0 0 1\n"
                  "f -3/-1/-1 -2/-1/-1 -1/-1/-1\n"
                  "v 0 0 1\nvt 0.5 0.5\nvn 1 0 0\n"
                  "f -4/-2/-1 -3/-1/-1 -1/-1/-1\n");
  const Mesh m = loadMesh(dir / "r.obj");
  ASSERT_EQ(m.triangleCount(), 2u);
  auto corner = [&](std::size_t t, int k) { return m.positions[m.triangle(t)[k]]; };
  EXPECT_EQ(corner(0, 0), Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(corner(0, 1), Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(corner(0, 2), Eigen::Vector3f(0, 1, 0));
  EXPECT_EQ(corner(1, 0), Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(corner(1, 1), Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(corner(1, 2), Eigen::Vector3f(0, 0, 1));
  // Normals and uvs as the file gives them (OBJ's v runs up: stored as 1 - v).
  EXPECT_EQ(m.normals[m.triangle(0)[0]], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(m.normals[m.triangle(1)[0]], Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(m.uvs[m.triangle(0)[0]], Eigen::Vector2f(0.25f, 0.25f));
  EXPECT_EQ(m.uvs[m.triangle(1)[0]], Eigen::Vector2f(0.25f, 0.25f));
  EXPECT_EQ(m.uvs[m.triangle(1)[1]], Eigen::Vector2f(0.5f, 0.5f));
}

// --- PLY ---------------------------------------------------------------------------------------

const std::string kPlyVertices =
    "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";

TEST(MalformedPly, FaceIndexPastTheVerticesOrNegative) {
  // loadMesh() computed normals before validating: these indices wrote out of bounds.
  test::TempDir dir;
  const std::string path = dir / "i.ply";
  const std::string header = "ply\nformat ascii 1.0\n" + kPlyVertices +
                             "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n0 1 0\n";
  expectLoadError(path, header + "3 0 1 3\n", "face 0 of 1: it indexes vertex 3 of 3");
  expectLoadError(path, header + "3 0 1 -5\n", "it indexes vertex -5 of 3");
  // A float index list: -5.0 would become a huge uint32.
  expectLoadError(path,
                  "ply\nformat ascii 1.0\n" + kPlyVertices +
                      "element face 1\nproperty list uchar float vertex_indices\nend_header\n"
                      "0 0 0\n1 0 0\n0 1 0\n3 0 1 -5\n",
                  "no integer list vertex_indices");
  // Binary: uint32 0xFFFFFFFB is -5 stored as an int.
  std::string binary = "ply\nformat binary_little_endian 1.0\n" + kPlyVertices +
                       "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  binary.append(36, '\0');
  binary += std::string("\x03\x00\x00\x00\x00\x01\x00\x00\x00\xfb\xff\xff\xff", 13);
  expectLoadError(path, binary, "it indexes vertex 4294967291 of 3");
}

TEST(MalformedPly, HugeCountsInATinyFileFailFastWithoutAllocating) {
  // About 100 bytes claiming 2e8 faces: 2.4 GB of indices were reserved before "truncated". The
  // counts are checked against the bytes after the header before anything is allocated.
  test::TempDir dir;
  const std::string path = dir / "f.ply";
  for (const char* format : {"binary_little_endian", "ascii"}) {
    std::string file = std::string("ply\nformat ") + format + " 1.0\nelement vertex 0\n" +
                       "property float x\nproperty float y\nproperty float z\n" +
                       "element face 200000000\nproperty list uchar uint vertex_indices\n" +
                       "end_header\n";
    file.append(12, '\0');
    test::writeText(path, file);
    std::string what;
    const double seconds = secondsOf([&] { what = inputErrorOf([&] { readPly(path); }); });
    EXPECT_THAT(what, HasSubstr("declares 200000000 face rows")) << format;
    EXPECT_LT(seconds, 0.5) << format;
  }
  // One face whose list claims 2e8 indices (800 MB as uint32) in 3 real bytes of indices.
  std::string list = "ply\nformat binary_little_endian 1.0\n" + kPlyVertices +
                     "element face 1\nproperty list uint uint vertex_indices\nend_header\n";
  list.append(36, '\0');
  const std::uint32_t claimed = 200000000;
  list.append(reinterpret_cast<const char*>(&claimed), 4);
  list.append(12, '\0');
  test::writeText(path, list);
  std::string what;
  const double seconds = secondsOf([&] { what = inputErrorOf([&] { loadMesh(path); }); });
  EXPECT_THAT(what, HasSubstr("face 0 of 1: the file ends early (truncated)"));
  EXPECT_LT(seconds, 0.5);
}

TEST(MalformedPly, ElementsWithoutPropertiesCostNothingPerRow) {
  // 10^15 rows of nothing: no bytes to check against the file, and looping over them took hours.
  test::TempDir dir;
  test::writeText(dir / "e.ply", "ply\nformat ascii 1.0\nelement nothing 1000000000000000\n" +
                                     kPlyVertices +
                                     "element face 1\nproperty list uchar int vertex_indices\n"
                                     "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  Mesh m;
  const double seconds = secondsOf([&] { m = readPly(dir / "e.ply"); });
  EXPECT_EQ(m.triangleCount(), 1u);
  EXPECT_LT(seconds, 0.5);
}

// --- glTF --------------------------------------------------------------------------------------

std::string base64(const std::string& bytes) {
  static const char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);  // n bytes: n + 1 digits
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k) {
      v = v << 8 | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    }
    for (std::size_t k = 0; k < 4; ++k) out += k <= n ? kDigits[(v >> (18 - 6 * k)) & 63] : '=';
  }
  return out;
}

/// A glTF file whose one buffer holds the triangle (0,0,0) (1,0,0) (0,1,0) as float VEC3 (bytes
/// 0..35) and `indices` as uint16 from byte 36; each JSON part can be replaced.
struct Gltf {
  std::string scenes = R"("scene": 0, "scenes": [{"nodes": [0]}])";
  std::string nodes = R"([{"mesh": 0}])";
  std::string primitive = R"({"attributes": {"POSITION": 0}, "indices": 1})";
  std::string bufferViews =
      R"([{"buffer": 0, "byteOffset": 0, "byteLength": 36},
          {"buffer": 0, "byteOffset": 36, "byteLength": 6}])";
  std::string accessors =
      R"([{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
          {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  std::string more;  ///< further top-level members, each followed by a comma
  std::vector<std::uint16_t> indices = {0, 1, 2};

  std::string text() const {
    const float positions[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    std::string bytes(reinterpret_cast<const char*>(positions), sizeof positions);
    for (std::uint16_t i : indices) bytes.append(reinterpret_cast<const char*>(&i), 2);
    bytes.resize((bytes.size() + 3) / 4 * 4, '\0');
    return "{\"asset\": {\"version\": \"2.0\"}, " + scenes + ", \"nodes\": " + nodes + ", " + more +
           "\"meshes\": [{\"primitives\": [" + primitive + "]}], " +
           "\"buffers\": [{\"byteLength\": " + std::to_string(bytes.size()) +
           ", \"uri\": \"data:application/octet-stream;base64," + base64(bytes) + "\"}], " +
           "\"bufferViews\": " + bufferViews + ", \"accessors\": " + accessors + "}";
  }
};

TEST(MalformedGltf, TheTestFileIsValid) {
  test::TempDir dir;
  test::writeText(dir / "t.gltf", Gltf().text());
  const Mesh m = loadMesh(dir / "t.gltf");
  ASSERT_EQ(m.triangleCount(), 1u);
  EXPECT_EQ(m.positions[1], Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(m.positions[2], Eigen::Vector3f(0, 1, 0));
}

TEST(MalformedGltf, NodeCyclesAndSharedChildren) {
  // The node visit recursed through cycles until the stack overflowed.
  test::TempDir dir;
  const std::string path = dir / "c.gltf";
  Gltf g;
  // A cycle outside the scene, with a node hanging below it, is reported too.
  g.nodes = R"([{"mesh": 0}, {"children": [2]}, {"children": [1, 3]}, {}])";
  expectLoadError(path, g.text(), "is its own ancestor (a cycle of children");
  g.nodes = R"([{"mesh": 0, "children": [0]}])";
  expectLoadError(path, g.text(), "node 0 is its own ancestor");
  g.nodes = R"([{"mesh": 0, "children": [1]}, {"children": [0]}])";
  expectLoadError(path, g.text(), "is its own ancestor");
  g.nodes = R"([{"children": [2]}, {"children": [2]}, {"mesh": 0}])";
  g.scenes = R"("scene": 0, "scenes": [{"nodes": [0, 1]}])";
  expectLoadError(path, g.text(), "node 2 is a child of both node 0 and node 1");
  g.nodes = R"([{"mesh": 0, "children": [5]}])";
  g.scenes = R"("scene": 0, "scenes": [{"nodes": [0]}])";
  expectLoadError(path, g.text(), "node 0 refers to node 5, which does not exist");
  g.nodes = R"([{"mesh": 0}])";
  g.scenes = R"("scene": 0, "scenes": [{"nodes": [0, 0]}])";
  expectLoadError(path, g.text(), "scene 0 lists node 0 twice");
  g.scenes = R"("scene": 0, "scenes": [{"nodes": [3]}])";
  expectLoadError(path, g.text(), "scene 0 refers to node 3, which does not exist");
  g.nodes = R"([{"mesh": 4}])";
  g.scenes = R"("scene": 0, "scenes": [{"nodes": [0]}])";
  expectLoadError(path, g.text(), "node 0 refers to mesh 4, which does not exist");
}

/// A chain of `depth` nodes, each the child of the one before and moved by 0.25 m along z; the
/// last one holds the mesh.
std::string nodeChain(int depth) {
  std::string nodes = "[";
  for (int i = 0; i < depth; ++i) {
    nodes += i ? ", " : "";
    nodes += "{\"translation\": [0, 0, 0.25]";
    nodes += i + 1 < depth ? ", \"children\": [" + std::to_string(i + 1) + "]}" : ", \"mesh\": 0}";
  }
  return nodes + "]";
}

TEST(MalformedGltf, DeepNodeChains) {
  test::TempDir dir;
  // 100000 levels overflowed the stack of the recursive visit.
  Gltf g;
  g.nodes = nodeChain(100000);
  std::string what;
  const double seconds = secondsOf([&] {
    test::writeText(dir / "deep.gltf", g.text());
    what = inputErrorOf([&] { loadMesh(dir / "deep.gltf"); });
  });
  EXPECT_THAT(what, HasSubstr("lies more than 1000 levels deep in the node hierarchy"));
  EXPECT_LT(seconds, 10.0);
  // 1000 levels load: the triangle moved by 1000 x 0.25 m = 250 m along z (exact in float: the
  // sums are multiples of 0.25 below 2^24 ulp).
  g.nodes = nodeChain(1000);
  test::writeText(dir / "ok.gltf", g.text());
  const Mesh m = loadMesh(dir / "ok.gltf");
  ASSERT_EQ(m.positions.size(), 3u);
  EXPECT_NEAR((m.positions[1] - Eigen::Vector3f(1, 0, 250)).norm(), 0.0f, 1e-4f);  // metres
}

TEST(MalformedGltf, AccessorsOutsideTheirBuffers) {
  test::TempDir dir;
  const std::string path = dir / "a.gltf";
  Gltf g;
  // 4 positions need 48 bytes of the 36-byte bufferView: read past the buffer.
  g.accessors = R"([{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(),
                  "accessor 0 (mesh 0 primitive 0 POSITION): 4 elements of 12 bytes every 12 "
                  "bytes from byte 0 do not fit in bufferView 0 (36 bytes)");
  // An offset of 2^32 bytes.
  g.accessors = R"([{"bufferView": 0, "byteOffset": 4294967296, "componentType": 5126,
                     "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(), "do not fit in bufferView 0");
  // A stride that walks past the view.
  g = Gltf();
  g.bufferViews = R"([{"buffer": 0, "byteOffset": 0, "byteLength": 36, "byteStride": 16},
                      {"buffer": 0, "byteOffset": 36, "byteLength": 6}])";
  expectLoadError(path, g.text(), "3 elements of 12 bytes every 16 bytes");
  // A bufferView beyond the 44-byte buffer.
  g.bufferViews = R"([{"buffer": 0, "byteOffset": 20, "byteLength": 36},
                      {"buffer": 0, "byteOffset": 36, "byteLength": 6}])";
  expectLoadError(path, g.text(), "bufferView 0 (36 bytes from byte 20) lies outside buffer 0");
  // References to what does not exist.
  g = Gltf();
  g.primitive = R"({"attributes": {"POSITION": 7}, "indices": 1})";
  expectLoadError(path, g.text(), "mesh 0 primitive 0 POSITION refers to accessor 7");
  g = Gltf();
  g.accessors = R"([{"bufferView": 5, "componentType": 5126, "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(), "refers to bufferView 5, which does not exist");
  // Layouts the spec forbids: float indices (-5.0 would become a huge uint32), integer positions.
  g = Gltf();
  g.accessors = R"([{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                    {"bufferView": 0, "componentType": 5126, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(), "expected SCALAR of unsigned byte, short or int");
  g.accessors = R"([{"bufferView": 0, "componentType": 5125, "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(), "expected VEC3 of float");
}

TEST(MalformedGltf, IndicesPastTheVerticesAndMismatchedAttributes) {
  test::TempDir dir;
  const std::string path = dir / "i.gltf";
  Gltf g;
  g.indices = {0, 1, 5};
  expectLoadError(path, g.text(),
                  "mesh 0 primitive 0 index 2 is vertex 5, but the primitive has 3 vertices");
  // Indices of a second primitive count from its own first vertex: index 3 is past its 3.
  g = Gltf();
  g.primitive = R"({"attributes": {"POSITION": 0}, "indices": 1},
                   {"attributes": {"POSITION": 0}, "indices": 2})";
  g.indices = {0, 1, 2, 1, 2, 3};
  g.bufferViews = R"([{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                      {"buffer": 0, "byteOffset": 36, "byteLength": 6},
                      {"buffer": 0, "byteOffset": 42, "byteLength": 6}])";
  g.accessors = R"([{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
                    {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}])";
  expectLoadError(path, g.text(), "mesh 0 primitive 1 index 2 is vertex 3");
  // 2 normals for 3 positions.
  g = Gltf();
  g.primitive = R"({"attributes": {"POSITION": 0, "NORMAL": 2}, "indices": 1})";
  g.accessors = R"([{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
                    {"bufferView": 0, "componentType": 5126, "count": 2, "type": "VEC3"}])";
  expectLoadError(path, g.text(), "has 2 NORMAL elements for 3 POSITION elements");
}

TEST(MalformedGltf, TexturesAndMaterialsOutOfRange) {
  test::TempDir dir;
  const std::string path = dir / "t.gltf";
  Gltf g;
  g.primitive = R"({"attributes": {"POSITION": 0}, "indices": 1, "material": 2})";
  expectLoadError(path, g.text(), "mesh 0 primitive 0 refers to material 2, which does not exist");
  g.primitive = R"({"attributes": {"POSITION": 0}, "indices": 1, "material": 0})";
  g.more = R"("materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 3}}}], )";
  expectLoadError(path, g.text(), "material 0 refers to texture 3, which does not exist");
  g.more = R"("materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
              "textures": [{"source": 4}], )";
  expectLoadError(path, g.text(), "texture 0 refers to image 4, which does not exist");
}

TEST(MalformedGltf, GlbBufferOfLengthZeroIsAnInputError) {
  // Found by fuzz/fuzz_mesh_glb: for a GLB whose buffer 0 has byteLength 0, tinygltf reads
  // data.at(0) of the empty buffer and throws std::out_of_range, which escaped as an internal
  // error. A GLB: 12-byte header, a JSON chunk, a 4-byte BIN chunk.
  std::string json = R"({"asset": {"version": "2.0"}, "buffers": [{"byteLength": 0}]})";
  json.resize((json.size() + 3) / 4 * 4, ' ');
  auto u32 = [](std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  const std::string bin(4, '\0');
  const std::string body = u32(static_cast<std::uint32_t>(json.size())) + "JSON" + json +
                           u32(static_cast<std::uint32_t>(bin.size())) + "BIN" + '\0' + bin;
  const std::string glb =
      "glTF" + u32(2) + u32(static_cast<std::uint32_t>(12 + body.size())) + body;
  test::TempDir dir;
  expectLoadError(dir / "empty-buffer.glb", glb, "is not a readable glTF file (tinygltf: vector");
}

}  // namespace
}  // namespace geomr
