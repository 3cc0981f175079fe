// Mesh files: OBJ (tinyobjloader), PLY (own reader), glTF 2.0 (tinygltf).

#include <tiny_gltf.h>
#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/mesh/mesh.hpp"

namespace geomr {

namespace {
namespace fs = std::filesystem;

void finish(Mesh& m, const std::string& path, bool haveNormals) {
  if (m.uvs.size() != m.positions.size()) m.uvs.assign(m.positions.size(), {0.0f, 0.0f});
  if (!haveNormals || m.normals.size() != m.positions.size()) computeVertexNormals(m);
  for (auto& n : m.normals) {
    const float len = n.norm();
    if (len > 0.0f) n /= len;
  }
  m.validate("mesh file '" + path + "'");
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

// --- PLY ---------------------------------------------------------------------------------------

struct PlyProperty {
  std::string name, type, countType;  // countType non-empty: a list
};
struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

std::size_t plySize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double plyBinary(const char* p, const std::string& t) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  if (t == "char" || t == "int8") return get(std::int8_t{});
  if (t == "uchar" || t == "uint8") return get(std::uint8_t{});
  if (t == "short" || t == "int16") return get(std::int16_t{});
  if (t == "ushort" || t == "uint16") return get(std::uint16_t{});
  if (t == "int" || t == "int32") return get(std::int32_t{});
  if (t == "uint" || t == "uint32") return get(std::uint32_t{});
  if (t == "float" || t == "float32") return get(float{});
  return get(double{});
}

Mesh loadPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("mesh file '" + path + "' cannot be opened");
  auto bad = [&](const std::string& why) {
    return InputError("mesh file '" + path + "' is not a valid PLY file: " + why);
  };
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) throw bad("no 'ply' magic line");
  std::string format;
  std::vector<PlyElement> elements;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream s(line);
    std::string word;
    s >> word;
    if (word == "format") {
      s >> format;
    } else if (word == "element") {
      PlyElement e;
      s >> e.name >> e.count;
      if (!s) throw bad("malformed element line '" + line + "'");
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw bad("property before any element");
      PlyProperty p;
      s >> p.type;
      if (p.type == "list") s >> p.countType >> p.type;
      s >> p.name;
      if (!s || plySize(p.type) == 0 || (!p.countType.empty() && plySize(p.countType) == 0)) {
        throw bad("malformed property line '" + line + "'");
      }
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      break;
    }
  }
  const bool ascii = format == "ascii";
  if (!ascii && format != "binary_little_endian") {
    throw bad("format '" + format + "' (expected ascii or binary_little_endian)");
  }
  Mesh m;
  bool haveNormals = false;
  std::vector<double> values;
  for (const auto& e : elements) {
    auto index = [&](const char* name) {
      for (std::size_t i = 0; i < e.properties.size(); ++i)
        if (e.properties[i].name == name) return static_cast<int>(i);
      return -1;
    };
    const int ix = index("x"), iy = index("y"), iz = index("z");
    const int inx = index("nx"), iny = index("ny"), inz = index("nz");
    int iu = index("u"), iv = index("v");
    if (iu < 0) iu = index("s"), iv = index("t");
    if (iu < 0) iu = index("texture_u"), iv = index("texture_v");
    if (e.name == "vertex" && (ix < 0 || iy < 0 || iz < 0)) throw bad("vertex without x y z");
    haveNormals = haveNormals || (e.name == "vertex" && inx >= 0);
    for (std::size_t r = 0; r < e.count; ++r) {
      values.clear();
      std::vector<std::uint32_t> face;
      std::istringstream row;
      if (ascii) {
        if (!std::getline(in, line)) throw bad("truncated " + e.name + " data");
        row.str(line);
      }
      for (const auto& p : e.properties) {
        auto read = [&](const std::string& type) {
          if (ascii) {
            double v;
            if (!(row >> v)) throw bad("truncated " + e.name + " row " + std::to_string(r));
            return v;
          }
          char buf[8];
          if (!in.read(buf, static_cast<std::streamsize>(plySize(type))))
            throw bad("truncated " + e.name + " data");
          return plyBinary(buf, type);
        };
        if (p.countType.empty()) {
          values.push_back(read(p.type));
        } else {
          const auto n = static_cast<std::size_t>(read(p.countType));
          std::vector<std::uint32_t> list(n);
          for (auto& v : list) v = static_cast<std::uint32_t>(read(p.type));
          if (p.name == "vertex_indices" || p.name == "vertex_index") face = list;
          values.push_back(0.0);
        }
      }
      if (e.name == "vertex") {
        m.positions.emplace_back(values[ix], values[iy], values[iz]);
        if (inx >= 0) m.normals.emplace_back(values[inx], values[iny], values[inz]);
        if (iu >= 0 && iv >= 0) m.uvs.emplace_back(values[iu], 1.0 - values[iv]);
      } else if (e.name == "face") {
        for (std::size_t k = 2; k < face.size(); ++k) {  // fan triangulation
          m.indices.insert(m.indices.end(), {face[0], face[k - 1], face[k]});
        }
      }
    }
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
    if (ext == ".ply") return loadPly(path);
    if (ext == ".gltf" || ext == ".glb") return loadGltf(path);
  } catch (const std::out_of_range&) {
    throw InputError("mesh file '" + path + "' refers to an element that does not exist");
  }
  throw InputError("mesh file '" + path + "': unknown format '" + ext +
                   "' (expected .obj, .ply, .gltf or .glb)");
}

}  // namespace geomr
