// Mesh files for rendering: OBJ (tinyobjloader), PLY (ply.cpp), glTF 2.0 (tinygltf).

#include <tiny_gltf.h>
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/mesh/mesh.hpp"
#include "geomr/mesh/ply.hpp"

namespace geomr {

namespace {
namespace fs = std::filesystem;

/// Completes a loaded mesh for rendering: uvs 0 where the file has none, normals computed where
/// it has none (or not for every vertex) and normalised, then checked.
void finish(Mesh& m, const std::string& path, bool haveNormals) {
  const std::string what = "mesh file '" + path + "'";
  if (m.positions.empty() || m.indices.empty()) throw InputError(what + ": mesh has no triangles");
  if (!m.hasUvs()) m.uvs.assign(m.positions.size(), {0.0f, 0.0f});
  if (!haveNormals || !m.hasNormals()) computeVertexNormals(m);
  for (auto& n : m.normals) {
    const float len = n.norm();
    if (len > 0.0f) n /= len;
  }
  m.validate(what);
}

Mesh loadObj(const std::string& path) {
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.mtl_search_path = fs::path(path).parent_path().string();
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path, config)) {
    throw InputError("mesh file '" + path + "' is not a readable OBJ file: " + reader.Error());
  }
  const auto& attrib = reader.GetAttrib();
  Mesh m;
  bool haveNormals = !attrib.normals.empty();
  // One output vertex per distinct (position, normal, uv) triple.
  std::map<std::tuple<int, int, int>, std::uint32_t> remap;
  for (const auto& shape : reader.GetShapes()) {
    for (const auto& idx : shape.mesh.indices) {
      const auto key = std::make_tuple(idx.vertex_index, idx.normal_index, idx.texcoord_index);
      auto it = remap.find(key);
      if (it == remap.end()) {
        if (idx.vertex_index < 0) throw InputError("mesh file '" + path + "': face without vertex");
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
  const auto& materials = reader.GetMaterials();
  if (!materials.empty() && !materials[0].diffuse_texname.empty()) {
    m.baseColorMap = (fs::path(path).parent_path() / materials[0].diffuse_texname).string();
  }
  finish(m, path, haveNormals);
  return m;
}

// --- glTF --------------------------------------------------------------------------------------

template <typename T>
std::vector<T> readAccessor(const tinygltf::Model& model, int accessorIndex, int components,
                            const std::string& path) {
  const auto& acc = model.accessors.at(static_cast<std::size_t>(accessorIndex));
  const auto& view = model.bufferViews.at(static_cast<std::size_t>(acc.bufferView));
  const auto& buffer = model.buffers.at(static_cast<std::size_t>(view.buffer));
  const int compSize = tinygltf::GetComponentSizeInBytes(acc.componentType);
  const int n = tinygltf::GetNumComponentsInType(acc.type);
  if (n != components || compSize <= 0) {
    throw InputError("mesh file '" + path + "': unexpected accessor layout");
  }
  const std::size_t stride = view.byteStride ? view.byteStride : compSize * n;
  std::vector<T> out(acc.count * components);
  for (std::size_t i = 0; i < acc.count; ++i) {
    const std::size_t base = view.byteOffset + acc.byteOffset + i * stride;
    if (base + compSize * n > buffer.data.size()) {
      throw InputError("mesh file '" + path + "': accessor outside its buffer");
    }
    for (int c = 0; c < n; ++c) {
      const unsigned char* p = buffer.data.data() + base + c * compSize;
      double v = 0.0;
      switch (acc.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
          float f;
          std::memcpy(&f, p, 4);
          v = f;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          std::uint32_t u;
          std::memcpy(&u, p, 4);
          v = u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          std::uint16_t u;
          std::memcpy(&u, p, 2);
          v = u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = *p;
          break;
        default:
          throw InputError("mesh file '" + path + "': unsupported component type");
      }
      out[i * components + c] = static_cast<T>(v);
    }
  }
  return out;
}

Mesh loadGltf(const std::string& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const bool binary = fs::path(path).extension() == ".glb";
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                         : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  if (!ok) throw InputError("mesh file '" + path + "' is not a readable glTF file: " + err);
  Mesh m;
  bool haveNormals = true;
  std::function<void(int, const Eigen::Affine3f&)> visit = [&](int nodeIndex,
                                                               const Eigen::Affine3f& parent) {
    const auto& node = model.nodes.at(static_cast<std::size_t>(nodeIndex));
    Eigen::Affine3f local = Eigen::Affine3f::Identity();
    if (node.matrix.size() == 16) {
      Eigen::Matrix4d mat;
      for (int i = 0; i < 16; ++i) mat(i % 4, i / 4) = node.matrix[i];
      local.matrix() = mat.cast<float>();
    } else {
      if (node.translation.size() == 3)
        local.translate(
            Eigen::Vector3f(node.translation[0], node.translation[1], node.translation[2]));
      if (node.rotation.size() == 4)
        local.rotate(Eigen::Quaternionf(node.rotation[3], node.rotation[0], node.rotation[1],
                                        node.rotation[2]));
      if (node.scale.size() == 3)
        local.scale(Eigen::Vector3f(node.scale[0], node.scale[1], node.scale[2]));
    }
    const Eigen::Affine3f world = parent * local;
    const Eigen::Matrix3f normalMatrix = world.linear().inverse().transpose();
    if (node.mesh >= 0) {
      for (const auto& prim : model.meshes.at(static_cast<std::size_t>(node.mesh)).primitives) {
        if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;
        const auto pos = prim.attributes.find("POSITION");
        if (pos == prim.attributes.end()) continue;
        const auto base = static_cast<std::uint32_t>(m.positions.size());
        const auto p = readAccessor<float>(model, pos->second, 3, path);
        for (std::size_t i = 0; i < p.size(); i += 3)
          m.positions.push_back(world * Eigen::Vector3f(p[i], p[i + 1], p[i + 2]));
        const auto nit = prim.attributes.find("NORMAL");
        if (nit != prim.attributes.end()) {
          const auto n = readAccessor<float>(model, nit->second, 3, path);
          for (std::size_t i = 0; i < n.size(); i += 3)
            m.normals.push_back(normalMatrix * Eigen::Vector3f(n[i], n[i + 1], n[i + 2]));
        } else {
          haveNormals = false;
          m.normals.resize(m.positions.size(), Eigen::Vector3f::Zero());
        }
        const auto uit = prim.attributes.find("TEXCOORD_0");
        if (uit != prim.attributes.end()) {
          const auto t = readAccessor<float>(model, uit->second, 2, path);
          for (std::size_t i = 0; i < t.size(); i += 2) m.uvs.emplace_back(t[i], t[i + 1]);
        } else {
          m.uvs.resize(m.positions.size(), Eigen::Vector2f::Zero());
        }
        if (prim.indices >= 0) {
          for (auto i : readAccessor<std::uint32_t>(model, prim.indices, 1, path))
            m.indices.push_back(base + i);
        } else {
          for (std::uint32_t i = 0; i < p.size() / 3; ++i) m.indices.push_back(base + i);
        }
        if (m.baseColorMap.empty() && prim.material >= 0) {
          const auto& mat = model.materials.at(static_cast<std::size_t>(prim.material));
          const int tex = mat.pbrMetallicRoughness.baseColorTexture.index;
          if (tex >= 0) {
            const int src = model.textures.at(static_cast<std::size_t>(tex)).source;
            if (src >= 0 && !model.images.at(static_cast<std::size_t>(src)).uri.empty())
              m.baseColorMap = (fs::path(path).parent_path() /
                                model.images.at(static_cast<std::size_t>(src)).uri)
                                   .string();
          }
        }
      }
    }
    for (int child : node.children) visit(child, world);
  };
  const int sceneIndex = model.defaultScene >= 0 ? model.defaultScene : 0;
  if (model.scenes.empty()) {
    for (std::size_t i = 0; i < model.nodes.size(); ++i)
      visit(static_cast<int>(i), Eigen::Affine3f::Identity());
  } else {
    for (int n : model.scenes.at(static_cast<std::size_t>(sceneIndex)).nodes)
      visit(n, Eigen::Affine3f::Identity());
  }
  finish(m, path, haveNormals);
  return m;
}

}  // namespace

Mesh loadMesh(const std::string& path) {
  if (!fs::exists(path)) throw InputError("mesh file '" + path + "' does not exist");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  try {
    if (ext == ".obj") return loadObj(path);
    if (ext == ".ply") {
      Mesh m = readPly(path);
      finish(m, path, m.hasNormals());
      return m;
    }
    if (ext == ".gltf" || ext == ".glb") return loadGltf(path);
  } catch (const std::out_of_range&) {
    throw InputError("mesh file '" + path + "' refers to an element that does not exist");
  }
  throw InputError("mesh file '" + path + "': unknown format '" + ext +
                   "' (expected .obj, .ply, .gltf or .glb)");
}

}  // namespace geomr
