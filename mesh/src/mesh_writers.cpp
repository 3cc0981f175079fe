// OBJ and glTF writers (PLY: ply.cpp). Both build the file in memory and hand it to
// writeTextAtomic(), GeoMR's one atomic writer.

#include "geomr/mesh/mesh_writers.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/mesh/ply.hpp"

namespace geomr {

namespace {

void checkWritable(const char* writer, const std::string& path, const Mesh& mesh,
                   const std::string& comment) {
  const std::string problem = mesh.inconsistency();
  if (!problem.empty())
    throw PreconditionError(std::string(writer) + " '" + path + "': " + problem);
  if (comment.find_first_of("\r\n") != std::string::npos) {
    throw PreconditionError(std::string(writer) + " '" + path + "': the comment must be one line");
  }
}

/// Appends `values` as " %.9g" each (9 significant digits restore every float exactly).
template <typename... T>
void appendFloats(std::string& out, T... values) {
  char buffer[24];
  for (const float v : {static_cast<float>(values)...}) {
    const int n = std::snprintf(buffer, sizeof buffer, " %.9g", static_cast<double>(v));
    out.append(buffer, static_cast<std::size_t>(n));
  }
}

/// sRGB-encoded 8-bit value to linear 0..1 (IEC 61966-2-1).
float srgbToLinear(std::uint8_t value) {
  const float c = static_cast<float>(value) / 255.0f;
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

/// Appends `bytes` to buffer 0 as a new bufferView (4-byte aligned); returns its index.
int addBufferView(tinygltf::Model& model, const void* bytes, std::size_t size, int target) {
  std::vector<unsigned char>& data = model.buffers[0].data;
  data.resize((data.size() + 3) / 4 * 4, 0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;
  const auto* begin = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), begin, begin + size);
  model.bufferViews.push_back(view);
  return static_cast<int>(model.bufferViews.size() - 1);
}

/// Adds a tightly packed float accessor of `components` per element over `values`.
int addFloatAccessor(tinygltf::Model& model, const std::vector<float>& values, int components,
                     int type) {
  tinygltf::Accessor a;
  a.bufferView = addBufferView(model, values.data(), values.size() * sizeof(float),
                               TINYGLTF_TARGET_ARRAY_BUFFER);
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = values.size() / static_cast<std::size_t>(components);
  a.type = type;
  model.accessors.push_back(a);
  return static_cast<int>(model.accessors.size() - 1);
}

template <typename V, typename F>
std::vector<float> flatten(const std::vector<V>& items, int components, F&& component) {
  std::vector<float> out;
  out.reserve(items.size() * static_cast<std::size_t>(components));
  for (const V& item : items) {
    for (int c = 0; c < components; ++c) out.push_back(component(item, c));
  }
  return out;
}

/// The glTF model of `mesh`: one buffer, one node, one mesh of one triangle primitive.
tinygltf::Model gltfModel(const Mesh& mesh, const std::string& generator) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = generator;
  model.scenes.emplace_back();
  model.defaultScene = 0;
  if (mesh.empty()) return model;  // accessors must hold at least one element
  model.buffers.emplace_back();

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  const std::vector<float> positions =
      flatten(mesh.positions, 3, [](const Eigen::Vector3f& p, int c) { return p[c]; });
  prim.attributes["POSITION"] = addFloatAccessor(model, positions, 3, TINYGLTF_TYPE_VEC3);
  const Eigen::AlignedBox3f box = mesh.bounds();
  model.accessors.back().minValues = {box.min().x(), box.min().y(), box.min().z()};
  model.accessors.back().maxValues = {box.max().x(), box.max().y(), box.max().z()};
  if (mesh.hasNormals()) {
    const std::vector<float> normals =
        flatten(mesh.normals, 3, [](const Eigen::Vector3f& n, int c) { return n[c]; });
    prim.attributes["NORMAL"] = addFloatAccessor(model, normals, 3, TINYGLTF_TYPE_VEC3);
  }
  if (mesh.hasUvs()) {
    const std::vector<float> uvs =
        flatten(mesh.uvs, 2, [](const Eigen::Vector2f& t, int c) { return t[c]; });
    prim.attributes["TEXCOORD_0"] = addFloatAccessor(model, uvs, 2, TINYGLTF_TYPE_VEC2);
  }
  if (mesh.hasColors()) {
    const std::vector<float> colors =
        flatten(mesh.colors, 3, [](const std::array<std::uint8_t, 3>& rgb, int c) {
          return srgbToLinear(rgb[static_cast<std::size_t>(c)]);
        });
    prim.attributes["COLOR_0"] = addFloatAccessor(model, colors, 3, TINYGLTF_TYPE_VEC3);
  }
  tinygltf::Accessor indices;
  indices.bufferView =
      addBufferView(model, mesh.indices.data(), mesh.indices.size() * sizeof(std::uint32_t),
                    TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  indices.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  indices.count = mesh.indices.size();
  indices.type = TINYGLTF_TYPE_SCALAR;
  model.accessors.push_back(indices);
  prim.indices = static_cast<int>(model.accessors.size() - 1);

  model.meshes.emplace_back();
  model.meshes[0].primitives.push_back(prim);
  model.nodes.emplace_back();
  model.nodes[0].mesh = 0;
  model.scenes[0].nodes.push_back(0);
  return model;
}

}  // namespace

std::optional<MeshFileFormat> meshFileFormatOf(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".ply") return MeshFileFormat::Ply;
  if (ext == ".obj") return MeshFileFormat::Obj;
  if (ext == ".glb") return MeshFileFormat::Glb;
  return std::nullopt;
}

void writeObj(const std::string& path, const Mesh& mesh, const std::string& comment) {
  checkWritable("writeObj", path, mesh, comment);
  const bool normals = mesh.hasNormals(), uvs = mesh.hasUvs(), colors = mesh.hasColors();
  std::string out = "# " + comment + "\n";
  out.reserve(out.size() + mesh.positions.size() * 96 + mesh.triangleCount() * 40);
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    const Eigen::Vector3f& p = mesh.positions[i];
    out += "v";
    appendFloats(out, p.x(), p.y(), p.z());
    if (colors) {
      const auto& c = mesh.colors[i];
      appendFloats(out, c[0] / 255.0f, c[1] / 255.0f, c[2] / 255.0f);
    }
    out += "\n";
  }
  for (const Eigen::Vector2f& t : uvs ? mesh.uvs : std::vector<Eigen::Vector2f>{}) {
    out += "vt";
    appendFloats(out, t.x(), 1.0f - t.y());  // OBJ's v runs up the texture
    out += "\n";
  }
  for (const Eigen::Vector3f& n : normals ? mesh.normals : std::vector<Eigen::Vector3f>{}) {
    out += "vn";
    appendFloats(out, n.x(), n.y(), n.z());
    out += "\n";
  }
  for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
    out += "f";
    for (const std::uint32_t index : mesh.triangle(t)) {
      // The same index for position, uv and normal: "i", "i/i", "i//i" or "i/i/i".
      const std::string i = std::to_string(index + 1u);
      out += " " + i;
      if (uvs || normals) out += "/" + (uvs ? i : std::string()) + (normals ? "/" + i : "");
    }
    out += "\n";
  }
  writeTextAtomic(path, out);
}

void writeGlb(const std::string& path, const Mesh& mesh, const std::string& generator) {
  checkWritable("writeGlb", path, mesh, generator);
  const tinygltf::Model model = gltfModel(mesh, generator);
  std::ostringstream bytes;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, bytes, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    throw InputError("cannot encode glTF file '" + path + "'");
  }
  writeTextAtomic(path, bytes.str());  // binary-safe: the bytes as they are
}

void writeMesh(const std::string& path, const Mesh& mesh, const std::string& comment) {
  const std::optional<MeshFileFormat> format = meshFileFormatOf(path);
  if (!format) {
    throw PreconditionError("writeMesh '" + path +
                            "': unknown mesh format (expected .ply, .obj or .glb)");
  }
  switch (*format) {
    case MeshFileFormat::Ply:
      writePly(path, mesh, comment);
      return;
    case MeshFileFormat::Obj:
      writeObj(path, mesh, comment);
      return;
    case MeshFileFormat::Glb:
      writeGlb(path, mesh, comment);
      return;
  }
}

}  // namespace geomr
