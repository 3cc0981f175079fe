#include "geomr/mesh/triangle_mesh.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "geomr/core/error.hpp"

namespace geomr {
namespace fs = std::filesystem;

namespace {

template <typename T>
void put(std::string& out, const T& value) {
  const char* p = reinterpret_cast<const char*>(&value);
  out.append(p, sizeof(T));
}

enum class Scalar { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

Scalar scalarType(const std::string& name, const std::string& path) {
  if (name == "char" || name == "int8") return Scalar::Int8;
  if (name == "uchar" || name == "uint8") return Scalar::UInt8;
  if (name == "short" || name == "int16") return Scalar::Int16;
  if (name == "ushort" || name == "uint16") return Scalar::UInt16;
  if (name == "int" || name == "int32") return Scalar::Int32;
  if (name == "uint" || name == "uint32") return Scalar::UInt32;
  if (name == "float" || name == "float32") return Scalar::Float32;
  if (name == "double" || name == "float64") return Scalar::Float64;
  throw InputError("PLY '" + path + "': unknown property type '" + name + "'");
}

std::size_t scalarSize(Scalar s) {
  switch (s) {
    case Scalar::Int8:
    case Scalar::UInt8:
      return 1;
    case Scalar::Int16:
    case Scalar::UInt16:
      return 2;
    case Scalar::Int32:
    case Scalar::UInt32:
    case Scalar::Float32:
      return 4;
    case Scalar::Float64:
      return 8;
  }
  return 0;
}

double readScalar(const char* p, Scalar s) {
  switch (s) {
    case Scalar::Int8:
      return *reinterpret_cast<const std::int8_t*>(p);
    case Scalar::UInt8:
      return *reinterpret_cast<const std::uint8_t*>(p);
    case Scalar::Int16: {
      std::int16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case Scalar::UInt16: {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case Scalar::Int32: {
      std::int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case Scalar::UInt32: {
      std::uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case Scalar::Float32: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case Scalar::Float64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
  }
  return 0.0;
}

struct Property {
  std::string name;
  Scalar type = Scalar::Float32;
  bool list = false;
  Scalar countType = Scalar::UInt8;
};

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> properties;
};

}  // namespace

void writePly(const std::string& path, const TriangleMesh& mesh) {
  const bool colors = mesh.hasColors();
  for (const auto& t : mesh.triangles) {
    for (std::uint32_t i : t) {
      if (i >= mesh.vertices.size()) {
        throw PreconditionError("writePly: triangle index " + std::to_string(i) + " of '" + path +
                                "' exceeds the " + std::to_string(mesh.vertices.size()) +
                                " vertices");
      }
    }
  }
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment GeoMR TSDF mesh, metres, world frame\n"
         << "element vertex " << mesh.vertices.size()
         << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (colors) header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header << "element face " << mesh.triangles.size()
         << "\nproperty list uchar uint vertex_indices\nend_header\n";
  std::string out = header.str();
  out.reserve(out.size() + mesh.vertices.size() * (colors ? 15 : 12) + mesh.triangles.size() * 13);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    put(out, mesh.vertices[i].x());
    put(out, mesh.vertices[i].y());
    put(out, mesh.vertices[i].z());
    if (colors) out.append(reinterpret_cast<const char*>(mesh.colors[i].data()), 3);
  }
  for (const auto& t : mesh.triangles) {
    put(out, std::uint8_t{3});
    for (std::uint32_t i : t) put(out, i);
  }
  // Same temporary-then-rename scheme as writeTextAtomic (image_io.cpp).
  const fs::path p(path);
  const std::string tmp = (p.parent_path() / ("." + p.filename().string() + ".tmp")).string();
  {
    std::ofstream file(tmp, std::ios::binary | std::ios::trunc);
    file.write(out.data(), static_cast<std::streamsize>(out.size()));
    file.close();
    if (!file) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw InputError("cannot write PLY '" + path + "'");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError("cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
  }
}

TriangleMesh readPly(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("PLY '" + path + "' cannot be opened");
  std::string line;
  std::getline(in, line);
  if (line != "ply") throw InputError("PLY '" + path + "' does not start with 'ply'");
  std::vector<Element> elements;
  bool binaryLe = false, ended = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream s(line);
    std::string word;
    s >> word;
    if (word == "format") {
      std::string fmt;
      s >> fmt;
      binaryLe = fmt == "binary_little_endian";
      if (!binaryLe) {
        throw InputError("PLY '" + path + "' is '" + fmt + "'; expected binary_little_endian");
      }
    } else if (word == "element") {
      Element e;
      s >> e.name >> e.count;
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) throw InputError("PLY '" + path + "': property before any element");
      Property p;
      std::string type;
      s >> type;
      if (type == "list") {
        std::string countType, itemType;
        s >> countType >> itemType;
        p.list = true;
        p.countType = scalarType(countType, path);
        p.type = scalarType(itemType, path);
      } else {
        p.type = scalarType(type, path);
      }
      s >> p.name;
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      ended = true;
      break;
    }
  }
  if (!ended || !binaryLe) throw InputError("PLY '" + path + "': no binary header end");
  const std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t pos = 0;
  auto need = [&](std::size_t n) {
    if (pos + n > body.size()) throw InputError("PLY '" + path + "' is truncated");
  };
  TriangleMesh mesh;
  for (const Element& e : elements) {
    if (e.name == "vertex") {
      int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1;
      for (int i = 0; i < static_cast<int>(e.properties.size()); ++i) {
        const auto& n = e.properties[i].name;
        if (e.properties[i].list) throw InputError("PLY '" + path + "': list in vertex element");
        if (n == "x") ix = i;
        if (n == "y") iy = i;
        if (n == "z") iz = i;
        if (n == "red") ir = i;
        if (n == "green") ig = i;
        if (n == "blue") ib = i;
      }
      if (ix < 0 || iy < 0 || iz < 0) throw InputError("PLY '" + path + "': vertex lacks x y z");
      const bool colors = ir >= 0 && ig >= 0 && ib >= 0;
      mesh.vertices.resize(e.count);
      if (colors) mesh.colors.resize(e.count);
      std::vector<double> values(e.properties.size());
      for (std::size_t v = 0; v < e.count; ++v) {
        for (std::size_t i = 0; i < e.properties.size(); ++i) {
          const std::size_t n = scalarSize(e.properties[i].type);
          need(n);
          values[i] = readScalar(body.data() + pos, e.properties[i].type);
          pos += n;
        }
        mesh.vertices[v] = Eigen::Vector3f(float(values[ix]), float(values[iy]), float(values[iz]));
        if (colors) {
          mesh.colors[v] = {std::uint8_t(values[ir]), std::uint8_t(values[ig]),
                            std::uint8_t(values[ib])};
        }
      }
    } else if (e.name == "face") {
      mesh.triangles.resize(e.count);
      for (std::size_t f = 0; f < e.count; ++f) {
        for (const Property& p : e.properties) {
          if (!p.list) {
            need(scalarSize(p.type));
            pos += scalarSize(p.type);
            continue;
          }
          need(scalarSize(p.countType));
          const auto count = static_cast<std::size_t>(readScalar(body.data() + pos, p.countType));
          pos += scalarSize(p.countType);
          if (p.name != "vertex_indices" && p.name != "vertex_index") {
            need(count * scalarSize(p.type));
            pos += count * scalarSize(p.type);
            continue;
          }
          if (count != 3) {
            throw InputError("PLY '" + path + "': face " + std::to_string(f) + " has " +
                             std::to_string(count) + " vertices; expected triangles");
          }
          for (std::size_t k = 0; k < 3; ++k) {
            need(scalarSize(p.type));
            const double index = readScalar(body.data() + pos, p.type);
            pos += scalarSize(p.type);
            if (index < 0 || index >= double(mesh.vertices.size())) {
              throw InputError("PLY '" + path + "': face " + std::to_string(f) +
                               " indexes a missing vertex");
            }
            mesh.triangles[f][k] = static_cast<std::uint32_t>(index);
          }
        }
      }
    } else {
      for (std::size_t i = 0; i < e.count; ++i) {
        for (const Property& p : e.properties) {
          if (p.list) {
            need(scalarSize(p.countType));
            const auto count = static_cast<std::size_t>(readScalar(body.data() + pos, p.countType));
            pos += scalarSize(p.countType);
            need(count * scalarSize(p.type));
            pos += count * scalarSize(p.type);
          } else {
            need(scalarSize(p.type));
            pos += scalarSize(p.type);
          }
        }
      }
    }
  }
  return mesh;
}

}  // namespace geomr
