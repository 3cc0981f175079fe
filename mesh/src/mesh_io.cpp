// Mesh files for rendering: OBJ (tinyobjloader), PLY (ply.cpp), glTF 2.0 (tinygltf). Every
// index a file holds is checked against what it indexes before anything is read through it, and
// the assembled mesh is validated before its normals are computed.

#include <tiny_gltf.h>
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>
#include <utility>

#include <Eigen/Geometry>

#include "file_bytes.hpp"
#include "geomr/core/error.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/mesh/ply.hpp"

namespace geomr {

namespace {
namespace fs = std::filesystem;

std::string meshFile(const std::string& path) { return "mesh file '" + path + "'"; }

InputError meshError(const std::string& path, const std::string& what) {
  return InputError(meshFile(path) + ": " + what);
}

/// A third-party parser's message on one line: its lines joined by "; ".
std::string oneLine(const std::string& message) {
  std::istringstream in(message);
  std::string out, line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) out += (out.empty() ? "" : "; ") + line;
  }
  return out;
}

/// Completes a loaded mesh for rendering: checks it (indices against the vertex count, attribute
/// counts, finite values) before anything indexes with it, sets uvs 0 where the file has none,
/// computes normals where it has none (or not for every vertex) and normalises them.
void finish(Mesh& m, const std::string& path, bool haveNormals) {
  const std::string what = meshFile(path);
  if (m.positions.empty() || m.indices.empty()) throw InputError(what + ": mesh has no triangles");
  m.validate(what);
  if (!m.hasUvs()) m.uvs.assign(m.positions.size(), {0.0f, 0.0f});
  if (!haveNormals || !m.hasNormals()) computeVertexNormals(m);
  for (auto& n : m.normals) {
    const float len = n.norm();
    if (len > 0.0f) n /= len;
  }
  m.validate(what);  // normals of huge (finite) coordinates overflow
}

// --- OBJ ---------------------------------------------------------------------------------------

enum ObjElement { kObjVertex, kObjTexcoord, kObjNormal };

/// Checks the corners of one face line (`corners`: the text after "f") against the `defined`
/// vertices, texture coordinates and normals, as the format resolves them: 1 is the first, -1
/// the last defined so far, 0 is invalid. A corner is v, v/vt, v//vn or v/vt/vn, each number read
/// by atoi() rules up to the next '/', space, tab or CR, as tinyobjloader reads it.
void checkObjFace(const char* corners, const long (&defined)[3], std::size_t lineNumber,
                  const std::string& path) {
  static const char* const kName[] = {"vertex", "texture coordinate", "normal"};
  static const char* const kPlural[] = {"vertices", "texture coordinates", "normals"};
  const char* corner = corners + std::strspn(corners, " \t");
  while (*corner != '\0') {
    const std::string cornerText(corner, std::strcspn(corner, " \t"));
    auto field = [&](ObjElement kind) {
      char* after = nullptr;
      const long index = std::strtol(corner, &after, 10);
      const long n = defined[kind];
      std::string problem;
      if (after == corner) {
        problem = std::string("has no ") + kName[kind] + " index";
      } else if (index == 0) {
        problem = std::string("refers to ") + kName[kind] +
                  " 0; OBJ indices start at 1 (negative ones count back from the last)";
      } else if (index > n || index < -n) {
        problem =
            std::string("refers to ") + kName[kind] + " " + std::to_string(index) + ", but " +
            std::to_string(n) + " " +
            (n == 1 ? std::string(kName[kind]) + " is" : std::string(kPlural[kind]) + " are") +
            " defined above this line";
      }
      if (!problem.empty()) {
        throw InputError(meshFile(path) + " line " + std::to_string(lineNumber) +
                         ": face corner '" + cornerText + "' " + problem);
      }
      corner += std::strcspn(corner, "/ \t\r");
    };
    field(kObjVertex);
    if (*corner == '/') {
      ++corner;
      if (*corner == '/') {
        ++corner;
        field(kObjNormal);
      } else {
        field(kObjTexcoord);
        if (*corner == '/') {
          ++corner;
          field(kObjNormal);
        }
      }
    }
    corner += std::strspn(corner, " \t\r");
  }
}

/// Checks every face corner of the OBJ text against the elements defined above its line.
/// tinyobjloader resolves the indices alike without bounding them, and its triangulation reads
/// positions through them, so this runs first. Lines are split and recognised as tinyobjloader
/// does (ends \n, \r\n or \r; leading spaces and tabs skipped; "v ", "vt ", "vn ", "f ").
void checkObjFaceIndices(const std::string& text, const std::string& path) {
  long defined[3] = {0, 0, 0};
  auto blank = [](char c) { return c == ' ' || c == '\t'; };
  std::size_t pos = 0, lineNumber = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find_first_of("\r\n", pos), text.size());
    const std::string line = text.substr(pos, end - pos);
    pos = end + (text.compare(end, 2, "\r\n") == 0 ? 2 : 1);
    ++lineNumber;
    const char* token = line.c_str() + std::strspn(line.c_str(), " \t");
    if (token[0] == 'v' && blank(token[1])) {
      ++defined[kObjVertex];
    } else if (token[0] == 'v' && token[1] == 't' && blank(token[2])) {
      ++defined[kObjTexcoord];
    } else if (token[0] == 'v' && token[1] == 'n' && blank(token[2])) {
      ++defined[kObjNormal];
    } else if (token[0] == 'f' && blank(token[1])) {
      checkObjFace(token + 2, defined, lineNumber, path);
    }
  }
}

Mesh loadObj(const std::string& path) {
  const std::string text = readFileBytes(path, meshFile(path));
  checkObjFaceIndices(text, path);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  std::istringstream in(text);
  const fs::path dir = fs::path(path).parent_path();
  tinyobj::MaterialFileReader mtl(dir.empty() ? std::string() : dir.string() + "/");
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &in, &mtl,
                        /*triangulate=*/true, /*default_vcols_fallback=*/true)) {
    throw InputError(meshFile(path) + " is not a readable OBJ file: " + oneLine(err));
  }
  Mesh m;
  bool haveNormals = !attrib.normals.empty();
  // One output vertex per distinct (position, normal, uv) triple; checkObjFaceIndices() bounded
  // every index (-1 for a normal or uv: none).
  std::map<std::tuple<int, int, int>, std::uint32_t> remap;
  for (const auto& shape : shapes) {
    for (const auto& idx : shape.mesh.indices) {
      const auto key = std::make_tuple(idx.vertex_index, idx.normal_index, idx.texcoord_index);
      auto it = remap.find(key);
      if (it == remap.end()) {
        const auto v = static_cast<std::size_t>(idx.vertex_index);
        m.positions.emplace_back(attrib.vertices[3 * v], attrib.vertices[3 * v + 1],
                                 attrib.vertices[3 * v + 2]);
        if (idx.normal_index >= 0) {
          const auto n = static_cast<std::size_t>(idx.normal_index);
          m.normals.emplace_back(attrib.normals[3 * n], attrib.normals[3 * n + 1],
                                 attrib.normals[3 * n + 2]);
        } else {
          haveNormals = false;
          m.normals.emplace_back(0.0f, 0.0f, 0.0f);
        }
        if (idx.texcoord_index >= 0) {
          const auto t = static_cast<std::size_t>(idx.texcoord_index);
          // OBJ's v runs up the image; GeoMR samples with rows from the top.
          m.uvs.emplace_back(attrib.texcoords[2 * t], 1.0f - attrib.texcoords[2 * t + 1]);
        } else {
          m.uvs.emplace_back(0.0f, 0.0f);
        }
        it = remap.emplace(key, static_cast<std::uint32_t>(m.positions.size() - 1)).first;
      }
      m.indices.push_back(it->second);
    }
  }
  if (!materials.empty() && !materials[0].diffuse_texname.empty()) {
    m.baseColorMap = (dir / materials[0].diffuse_texname).string();
  }
  finish(m, path, haveNormals);
  return m;
}

// --- glTF --------------------------------------------------------------------------------------

/// Most node levels accepted below a scene root: modelling tools nest a few dozen; thousands come
/// from broken or hostile files, and float transforms chained that far lose their precision.
constexpr int kMaxGltfNodeDepth = 1000;

/// What an accessor must hold for its use (glTF 2.0 specification, section 3.7.2.1).
enum class AccessorUse {
  kVec3Float,  ///< POSITION, NORMAL: VEC3 of float
  kTexcoord,   ///< TEXCOORD_0: VEC2 of float, or of normalized unsigned byte or short
  kIndex,      ///< indices: SCALAR of unsigned byte, short or int
};

/// Reads the default scene of a parsed glTF model into a Mesh, checking each reference the file
/// holds (scene to node, node to node and mesh, primitive to accessor and material, accessor to
/// bufferView to buffer, material to texture to image) before following it, the node hierarchy
/// for cycles, shared children and depth, and every index against its primitive's vertex count.
class GltfReader {
 public:
  GltfReader(const tinygltf::Model& model, const std::string& path) : mModel(model), mPath(path) {}

  Mesh read() const;

 private:
  InputError error(const std::string& what) const { return meshError(mPath, what); }

  /// `items[index]` when it exists, else an InputError saying that `referrer` refers to a
  /// `kind` that does not exist.
  template <typename T>
  const T& element(const std::vector<T>& items, int index, const char* kind,
                   const std::string& referrer) const {
    if (index < 0 || static_cast<std::size_t>(index) >= items.size()) {
      throw error(referrer + " refers to " + kind + " " + std::to_string(index) +
                  ", which does not exist (the file has " + std::to_string(items.size()) + ")");
    }
    return items[static_cast<std::size_t>(index)];
  }

  std::vector<int> nodeParents() const;
  std::vector<int> sceneRoots(const std::vector<int>& parents) const;
  /// The values of accessor `index` (components per element as `use` needs), floats as stored,
  /// normalized integers scaled to 0..1, indices as integers.
  std::vector<double> readAccessor(int index, AccessorUse use, const std::string& what) const;
  void appendPrimitive(const tinygltf::Primitive& prim, const std::string& name,
                       const Eigen::Affine3f& world, Mesh& m, bool& haveNormals) const;
  std::string baseColorMap(const tinygltf::Primitive& prim, const std::string& name) const;

  const tinygltf::Model& mModel;
  const std::string& mPath;
};

/// Each node's parent (-1 for a root), after checking that the nodes form disjoint trees (glTF
/// 2.0 section 3.5.3: no cycles, at most one parent per node) at most kMaxGltfNodeDepth deep.
std::vector<int> GltfReader::nodeParents() const {
  const std::size_t n = mModel.nodes.size();
  std::vector<int> parents(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string node = "node " + std::to_string(i);
    for (int child : mModel.nodes[i].children) {
      element(mModel.nodes, child, "node", node);
      const int other = parents[static_cast<std::size_t>(child)];
      if (other >= 0) {
        throw error("node " + std::to_string(child) + " is a child of both node " +
                    std::to_string(other) + " and " + node +
                    " (the node hierarchy must be a tree)");
      }
      parents[static_cast<std::size_t>(child)] = static_cast<int>(i);
    }
  }
  // Breadth-first from the roots, no recursion; a node left unreached lies in or below a cycle.
  std::vector<int> depth(n, -1), queue;
  for (std::size_t i = 0; i < n; ++i) {
    if (parents[i] < 0) {
      depth[i] = 1;
      queue.push_back(static_cast<int>(i));
    }
  }
  for (std::size_t q = 0; q < queue.size(); ++q) {
    const auto node = static_cast<std::size_t>(queue[q]);
    for (int child : mModel.nodes[node].children) {
      const auto c = static_cast<std::size_t>(child);
      depth[c] = depth[node] + 1;
      if (depth[c] > kMaxGltfNodeDepth) {
        throw error("node " + std::to_string(child) + " lies more than " +
                    std::to_string(kMaxGltfNodeDepth) + " levels deep in the node hierarchy (" +
                    std::to_string(kMaxGltfNodeDepth) + " at most)");
      }
      queue.push_back(child);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (depth[i] > 0) continue;
    // Every node above an unreached one has a parent: n steps up end inside the cycle.
    auto inCycle = i;
    for (std::size_t step = 0; step < n; ++step) {
      inCycle = static_cast<std::size_t>(parents[inCycle]);
    }
    throw error("node " + std::to_string(inCycle) +
                " is its own ancestor (a cycle of children; the node hierarchy must be a tree)");
  }
  return parents;
}

/// The root nodes of the default scene, checked (they exist, are roots, none twice); every root
/// node when the file has no scene.
std::vector<int> GltfReader::sceneRoots(const std::vector<int>& parents) const {
  std::vector<int> roots;
  if (mModel.scenes.empty()) {
    for (std::size_t i = 0; i < parents.size(); ++i) {
      if (parents[i] < 0) roots.push_back(static_cast<int>(i));
    }
    return roots;
  }
  const int sceneIndex = mModel.defaultScene >= 0 ? mModel.defaultScene : 0;
  const auto& scene = element(mModel.scenes, sceneIndex, "scene", "the default scene");
  const std::string name = "scene " + std::to_string(sceneIndex);
  std::vector<bool> listed(parents.size(), false);
  for (int root : scene.nodes) {
    element(mModel.nodes, root, "node", name);
    const auto r = static_cast<std::size_t>(root);
    if (parents[r] >= 0) {
      throw error(name + " lists node " + std::to_string(root) + ", a child of node " +
                  std::to_string(parents[r]) + " (a scene lists root nodes)");
    }
    if (listed[r]) throw error(name + " lists node " + std::to_string(root) + " twice");
    listed[r] = true;
  }
  return scene.nodes;
}

std::vector<double> GltfReader::readAccessor(int index, AccessorUse use,
                                             const std::string& what) const {
  const auto& acc = element(mModel.accessors, index, "accessor", what);
  const std::string name = "accessor " + std::to_string(index) + " (" + what + ")";
  const int type = acc.type, component = acc.componentType;
  bool layoutOk = false;
  const char* expected = "";
  switch (use) {
    case AccessorUse::kVec3Float:
      layoutOk = type == TINYGLTF_TYPE_VEC3 && component == TINYGLTF_COMPONENT_TYPE_FLOAT;
      expected = "VEC3 of float";
      break;
    case AccessorUse::kTexcoord:
      layoutOk = type == TINYGLTF_TYPE_VEC2 &&
                 (component == TINYGLTF_COMPONENT_TYPE_FLOAT ||
                  (acc.normalized && (component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                      component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT)));
      expected = "VEC2 of float, or of normalized unsigned byte or short";
      break;
    case AccessorUse::kIndex:
      layoutOk = type == TINYGLTF_TYPE_SCALAR && !acc.normalized &&
                 (component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                  component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ||
                  component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
      expected = "SCALAR of unsigned byte, short or int";
      break;
  }
  if (!layoutOk) {
    throw error(name + " has type " + std::to_string(type) + " and component type " +
                std::to_string(component) + "; expected " + expected);
  }
  if (acc.sparse.isSparse) throw error(name + " is sparse, which is not supported");
  if (acc.bufferView < 0) throw error(name + " has no bufferView");
  const std::string viewName = "bufferView " + std::to_string(acc.bufferView);
  const auto& view = element(mModel.bufferViews, acc.bufferView, "bufferView", name);
  const auto& buffer = element(mModel.buffers, view.buffer, "buffer", viewName);
  const std::size_t bufferBytes = buffer.data.size();
  if (view.byteLength > bufferBytes || view.byteOffset > bufferBytes - view.byteLength) {
    throw error(viewName + " (" + std::to_string(view.byteLength) + " bytes from byte " +
                std::to_string(view.byteOffset) + ") lies outside buffer " +
                std::to_string(view.buffer) + " (" + std::to_string(bufferBytes) + " bytes)");
  }
  const auto componentBytes = static_cast<std::size_t>(
      tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(component)));
  const auto components = static_cast<std::size_t>(tinygltf::GetNumComponentsInType(type));
  const std::size_t elementBytes = componentBytes * components;
  const std::size_t stride = view.byteStride ? view.byteStride : elementBytes;
  if (stride < elementBytes) {
    throw error(viewName + " has a byteStride of " + std::to_string(stride) + " bytes, less than " +
                name + "'s " + std::to_string(elementBytes) + "-byte elements");
  }
  // The last element ends at byteOffset + (count - 1) * stride + elementBytes <= byteLength;
  // written without the products that could overflow.
  const std::size_t room = view.byteLength;
  if (acc.count > 0 && (acc.byteOffset > room || elementBytes > room - acc.byteOffset ||
                        acc.count - 1 > (room - acc.byteOffset - elementBytes) / stride)) {
    throw error(name + ": " + std::to_string(acc.count) + " elements of " +
                std::to_string(elementBytes) + " bytes every " + std::to_string(stride) +
                " bytes from byte " + std::to_string(acc.byteOffset) + " do not fit in " +
                viewName + " (" + std::to_string(room) + " bytes)");
  }
  // Bounded by the buffer's size now.
  std::vector<double> values(acc.count * components);
  const unsigned char* first = buffer.data.data() + view.byteOffset + acc.byteOffset;
  const double scale = !acc.normalized                                      ? 1.0
                       : component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? 1.0 / 255.0
                                                                            : 1.0 / 65535.0;
  for (std::size_t i = 0; i < acc.count; ++i) {
    for (std::size_t c = 0; c < components; ++c) {
      const unsigned char* p = first + i * stride + c * componentBytes;
      double v = 0.0;
      if (component == TINYGLTF_COMPONENT_TYPE_FLOAT) {
        float f;
        std::memcpy(&f, p, 4);
        v = f;
      } else if (component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
        std::uint32_t u;
        std::memcpy(&u, p, 4);
        v = u;
      } else if (component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
        std::uint16_t u;
        std::memcpy(&u, p, 2);
        v = u;
      } else {
        v = *p;
      }
      values[i * components + c] = v * scale;
    }
  }
  return values;
}

/// The file named by the base colour texture of `prim`'s material, or "" when it has none (or
/// only an embedded image).
std::string GltfReader::baseColorMap(const tinygltf::Primitive& prim,
                                     const std::string& name) const {
  if (prim.material < 0) return {};
  const auto& material = element(mModel.materials, prim.material, "material", name);
  const int textureIndex = material.pbrMetallicRoughness.baseColorTexture.index;
  if (textureIndex < 0) return {};
  const auto& texture = element(mModel.textures, textureIndex, "texture",
                                "material " + std::to_string(prim.material));
  if (texture.source < 0) return {};
  const auto& image =
      element(mModel.images, texture.source, "image", "texture " + std::to_string(textureIndex));
  return image.uri.empty() ? std::string() : (fs::path(mPath).parent_path() / image.uri).string();
}

/// Appends the triangles of `prim` (named `name` in errors) placed by `world`.
void GltfReader::appendPrimitive(const tinygltf::Primitive& prim, const std::string& name,
                                 const Eigen::Affine3f& world, Mesh& m, bool& haveNormals) const {
  if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) return;
  const auto pos = prim.attributes.find("POSITION");
  if (pos == prim.attributes.end()) return;
  const auto p = readAccessor(pos->second, AccessorUse::kVec3Float, name + " POSITION");
  const std::size_t count = p.size() / 3;
  if (count > std::numeric_limits<std::uint32_t>::max() - m.positions.size()) {
    throw error("has more vertices than 32-bit indices can address");
  }
  const auto base = static_cast<std::uint32_t>(m.positions.size());
  for (std::size_t i = 0; i < p.size(); i += 3) {
    m.positions.push_back(world * Eigen::Vector3d(p[i], p[i + 1], p[i + 2]).cast<float>());
  }
  auto sameCount = [&](std::size_t values, std::size_t perElement, const char* attribute) {
    if (values / perElement != count) {
      throw error(name + " has " + std::to_string(values / perElement) + " " + attribute +
                  " elements for " + std::to_string(count) + " POSITION elements");
    }
  };
  const auto nit = prim.attributes.find("NORMAL");
  if (nit != prim.attributes.end()) {
    const auto n = readAccessor(nit->second, AccessorUse::kVec3Float, name + " NORMAL");
    sameCount(n.size(), 3, "NORMAL");
    const Eigen::Matrix3f normalMatrix = world.linear().inverse().transpose();
    for (std::size_t i = 0; i < n.size(); i += 3) {
      m.normals.push_back(normalMatrix * Eigen::Vector3d(n[i], n[i + 1], n[i + 2]).cast<float>());
    }
  } else {
    haveNormals = false;
    m.normals.resize(m.positions.size(), Eigen::Vector3f::Zero());
  }
  const auto uit = prim.attributes.find("TEXCOORD_0");
  if (uit != prim.attributes.end()) {
    const auto t = readAccessor(uit->second, AccessorUse::kTexcoord, name + " TEXCOORD_0");
    sameCount(t.size(), 2, "TEXCOORD_0");
    for (std::size_t i = 0; i < t.size(); i += 2) {
      m.uvs.emplace_back(static_cast<float>(t[i]), static_cast<float>(t[i + 1]));
    }
  } else {
    m.uvs.resize(m.positions.size(), Eigen::Vector2f::Zero());
  }
  if (prim.indices >= 0) {
    const auto indices = readAccessor(prim.indices, AccessorUse::kIndex, name + " indices");
    for (std::size_t k = 0; k < indices.size(); ++k) {
      if (indices[k] >= static_cast<double>(count)) {
        throw error(name + " index " + std::to_string(k) + " is vertex " +
                    std::to_string(static_cast<std::uint64_t>(indices[k])) +
                    ", but the primitive has " + std::to_string(count) + " vertices");
      }
      m.indices.push_back(base + static_cast<std::uint32_t>(indices[k]));
    }
  } else {
    for (std::uint32_t i = 0; i < count; ++i) m.indices.push_back(base + i);
  }
  const std::string map = baseColorMap(prim, name);
  if (m.baseColorMap.empty()) m.baseColorMap = map;
}

/// The node's own transform: its matrix, or translation * rotation * scale.
Eigen::Affine3f localTransform(const tinygltf::Node& node) {
  Eigen::Affine3f local = Eigen::Affine3f::Identity();
  if (node.matrix.size() == 16) {
    Eigen::Matrix4d mat;
    for (int i = 0; i < 16; ++i) mat(i % 4, i / 4) = node.matrix[static_cast<std::size_t>(i)];
    local.matrix() = mat.cast<float>();
    return local;
  }
  if (node.translation.size() == 3) {
    local.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2])
                        .cast<float>());
  }
  if (node.rotation.size() == 4) {
    local.rotate(
        Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2])
            .cast<float>());
  }
  if (node.scale.size() == 3) {
    local.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]).cast<float>());
  }
  return local;
}

Mesh GltfReader::read() const {
  const std::vector<int> roots = sceneRoots(nodeParents());
  Mesh m;
  bool haveNormals = true;
  // Depth first, children in their order, with an explicit stack: nodeParents() ruled out cycles.
  std::vector<std::pair<int, Eigen::Affine3f>> stack;
  for (auto r = roots.rbegin(); r != roots.rend(); ++r) {
    stack.emplace_back(*r, Eigen::Affine3f::Identity());
  }
  while (!stack.empty()) {
    const auto [nodeIndex, parentWorld] = stack.back();
    stack.pop_back();
    const tinygltf::Node& node = mModel.nodes[static_cast<std::size_t>(nodeIndex)];
    const Eigen::Affine3f world = parentWorld * localTransform(node);
    if (node.mesh >= 0) {
      const auto& mesh =
          element(mModel.meshes, node.mesh, "mesh", "node " + std::to_string(nodeIndex));
      for (std::size_t i = 0; i < mesh.primitives.size(); ++i) {
        appendPrimitive(mesh.primitives[i],
                        "mesh " + std::to_string(node.mesh) + " primitive " + std::to_string(i),
                        world, m, haveNormals);
      }
    }
    for (auto c = node.children.rbegin(); c != node.children.rend(); ++c) {
      stack.emplace_back(*c, world);
    }
  }
  finish(m, mPath, haveNormals);
  return m;
}

Mesh loadGltf(const std::string& path, bool binary) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  bool ok = false;
  try {
    ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  } catch (const std::exception& e) {
    // tinygltf itself throws on some malformed files (a GLB buffer of byteLength 0 reads
    // data.at(0) of an empty vector): bad bytes, so an input error like any other.
    throw InputError(meshFile(path) +
                     " is not a readable glTF file (tinygltf: " + oneLine(e.what()) + ")");
  }
  if (!ok) throw InputError(meshFile(path) + " is not a readable glTF file: " + oneLine(err));
  return GltfReader(model, path).read();
}

}  // namespace

Mesh loadMesh(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(meshFile(path) + " does not exist");
  if (!fs::is_regular_file(path, ec)) throw InputError(meshFile(path) + " is not a file");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".obj") return loadObj(path);
  if (ext == ".ply") {
    Mesh m = readPly(path);
    finish(m, path, m.hasNormals());
    return m;
  }
  if (ext == ".gltf" || ext == ".glb") return loadGltf(path, ext == ".glb");
  throw InputError(meshFile(path) + ": unknown format '" + ext +
                   "' (expected .obj, .ply, .gltf or .glb)");
}

}  // namespace geomr
