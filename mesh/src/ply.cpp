// PLY reader (ASCII and binary of both byte orders) and binary little-endian writer.

#include "geomr/mesh/ply.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>
#include <string_view>
#include <vector>

#include "file_bytes.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"

namespace geomr {

namespace {

// --- the format's vocabulary -------------------------------------------------------------------

enum class Scalar { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

struct ScalarInfo {
  std::string_view name, alias;  // PLY 1.0 name and its sized alias
  Scalar type;
  std::size_t bytes;
  double lowest, highest;  // range of the integer types (unused for floats)
};

constexpr ScalarInfo kScalars[] = {
    {"char", "int8", Scalar::Int8, 1, -128.0, 127.0},
    {"uchar", "uint8", Scalar::UInt8, 1, 0.0, 255.0},
    {"short", "int16", Scalar::Int16, 2, -32768.0, 32767.0},
    {"ushort", "uint16", Scalar::UInt16, 2, 0.0, 65535.0},
    {"int", "int32", Scalar::Int32, 4, -2147483648.0, 2147483647.0},
    {"uint", "uint32", Scalar::UInt32, 4, 0.0, 4294967295.0},
    {"float", "float32", Scalar::Float32, 4, 0.0, 0.0},
    {"double", "float64", Scalar::Float64, 8, 0.0, 0.0},
};

const ScalarInfo& info(Scalar s) { return kScalars[static_cast<int>(s)]; }
bool isInteger(Scalar s) { return s != Scalar::Float32 && s != Scalar::Float64; }

std::optional<Scalar> parseScalar(std::string_view name) {
  for (const ScalarInfo& s : kScalars) {
    if (name == s.name || name == s.alias) return s.type;
  }
  return std::nullopt;
}

enum class Format { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct Property {
  std::string name;
  Scalar type = Scalar::Float32;  // of the value, or of a list's items
  bool isList = false;
  Scalar countType = Scalar::UInt8;  // of a list's length
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;

  int find(std::string_view property) const {
    for (std::size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == property) return static_cast<int>(i);
    }
    return -1;
  }
};

struct Header {
  Format format = Format::Ascii;
  std::vector<Element> elements;
  std::size_t bodyOffset = 0;  // bytes from the start of the file
};

InputError plyError(const std::string& path, const std::string& what) {
  return InputError("PLY file '" + path + "': " + what);
}

/// A problem in the body; readBody() adds the file, element and row.
struct BodyError {
  std::string what;
};

bool hostIsBigEndian() {
  const std::uint16_t probe = 1;
  unsigned char first = 0;
  std::memcpy(&first, &probe, 1);
  return first == 0;
}

// --- header ------------------------------------------------------------------------------------

Header parseHeader(const std::string& data, const std::string& path) {
  Header h;
  bool haveFormat = false;
  std::size_t pos = 0, lineNumber = 0;
  while (true) {
    const std::size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) throw plyError(path, "the header has no end_header line");
    std::string line = data.substr(pos, eol - pos);
    pos = eol + 1;
    ++lineNumber;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (lineNumber == 1) {
      if (line != "ply") throw plyError(path, "does not start with the line 'ply'");
      continue;
    }
    auto bad = [&](const std::string& expected) {
      return plyError(path, "header line " + std::to_string(lineNumber) + " '" + line +
                                "': expected " + expected);
    };
    std::istringstream s(line);
    std::string word;
    s >> word;
    if (word == "end_header") break;
    if (word.empty() || word == "comment" || word == "obj_info") continue;
    if (word == "format") {
      std::string name, version, extra;
      s >> name >> version;
      if (version != "1.0" || (s >> extra)) {
        throw bad("'format ascii|binary_little_endian|binary_big_endian 1.0'");
      }
      if (name == "ascii") {
        h.format = Format::Ascii;
      } else if (name == "binary_little_endian") {
        h.format = Format::BinaryLittleEndian;
      } else if (name == "binary_big_endian") {
        h.format = Format::BinaryBigEndian;
      } else {
        throw bad("format ascii, binary_little_endian or binary_big_endian");
      }
      haveFormat = true;
    } else if (word == "element") {
      Element e;
      std::string count, extra;
      s >> e.name >> count;
      const auto [end, ec] = std::from_chars(count.data(), count.data() + count.size(), e.count);
      if (e.name.empty() || count.empty() || ec != std::errc() ||
          end != count.data() + count.size() || (s >> extra)) {
        throw bad("'element NAME COUNT' with a count >= 0");
      }
      for (const Element& other : h.elements) {
        if (other.name == e.name) throw bad("one element '" + e.name + "'");
      }
      h.elements.push_back(e);
    } else if (word == "property") {
      if (h.elements.empty()) throw bad("an element line before the first property");
      Property p;
      std::string type, extra;
      s >> type;
      if (type == "list") {
        std::string countType, itemType;
        s >> countType >> itemType;
        const auto c = parseScalar(countType), i = parseScalar(itemType);
        if (!c || !isInteger(*c) || !i) throw bad("'property list INTEGER_TYPE TYPE NAME'");
        p.isList = true;
        p.countType = *c;
        p.type = *i;
      } else {
        const auto t = parseScalar(type);
        if (!t) throw bad("'property TYPE NAME' with a PLY scalar type");
        p.type = *t;
      }
      s >> p.name;
      if (p.name.empty() || (s >> extra)) throw bad("'property TYPE NAME'");
      if (h.elements.back().find(p.name) >= 0) throw bad("one property '" + p.name + "'");
      h.elements.back().properties.push_back(p);
    } else {
      throw bad("format, element, property, comment, obj_info or end_header");
    }
  }
  if (!haveFormat) throw plyError(path, "the header has no format line");
  h.bodyOffset = pos;
  return h;
}

/// The list property of a face element that holds its vertex indices, or null.
const Property* faceIndexList(const Element& e) {
  if (e.name != "face") return nullptr;
  for (const char* name : {"vertex_indices", "vertex_index"}) {
    const int i = e.find(name);
    if (i >= 0 && e.properties[i].isList) return &e.properties[i];
  }
  return nullptr;
}

/// Throws InputError unless the body can hold every declared row: a binary row takes at least
/// its scalars, list lengths and a face's 3 indices, an ASCII row at least one character and one
/// separator per value. Run before anything is allocated by those counts.
void checkCountsFitFile(const Header& h, std::size_t bodyBytes, const std::string& path) {
  const bool ascii = h.format == Format::Ascii;
  std::uint64_t budget = bodyBytes + (ascii ? 1 : 0);  // the last ASCII value needs no separator
  for (const Element& e : h.elements) {
    std::uint64_t rowBytes = 0;
    const Property* indexList = faceIndexList(e);
    for (const Property& p : e.properties) {
      const std::uint64_t items = &p == indexList ? 3 : 0;
      rowBytes += ascii ? 2 * (1 + items)
                        : info(p.isList ? p.countType : p.type).bytes + items * info(p.type).bytes;
    }
    if (rowBytes == 0) continue;
    if (e.count > budget / rowBytes) {
      throw plyError(path, "declares " + std::to_string(e.count) + " " + e.name +
                               " rows of at least " + std::to_string(rowBytes) +
                               " bytes each, but only " + std::to_string(bodyBytes) +
                               " bytes follow the header (truncated or a wrong count)");
    }
    budget -= e.count * rowBytes;
  }
}

// --- body readers: one value at a time, in file order ------------------------------------------

class BinaryReader {
 public:
  BinaryReader(const char* begin, const char* end, bool bigEndian)
      : mPos(begin), mEnd(end), mSwap(bigEndian != hostIsBigEndian()) {}

  double read(Scalar type) {
    const std::size_t n = info(type).bytes;
    need(n);
    unsigned char b[8];
    std::memcpy(b, mPos, n);
    mPos += n;
    if (mSwap) std::reverse(b, b + n);
    switch (type) {
      case Scalar::Int8:
        return as<std::int8_t>(b);
      case Scalar::UInt8:
        return as<std::uint8_t>(b);
      case Scalar::Int16:
        return as<std::int16_t>(b);
      case Scalar::UInt16:
        return as<std::uint16_t>(b);
      case Scalar::Int32:
        return as<std::int32_t>(b);
      case Scalar::UInt32:
        return as<std::uint32_t>(b);
      case Scalar::Float32:
        return as<float>(b);
      case Scalar::Float64:
        return as<double>(b);
    }
    return 0.0;
  }

  void skip(Scalar type, std::uint64_t count) {
    const std::uint64_t bytes = count * info(type).bytes;  // count < 2^32: no overflow
    need(bytes);
    mPos += bytes;
  }

 private:
  template <typename T>
  static double as(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return static_cast<double>(v);
  }
  void need(std::uint64_t bytes) const {
    if (static_cast<std::uint64_t>(mEnd - mPos) < bytes) {
      throw BodyError{"the file ends early (truncated)"};
    }
  }

  const char* mPos;
  const char* mEnd;
  bool mSwap;
};

class AsciiReader {
 public:
  AsciiReader(const char* begin, const char* end) : mPos(begin), mEnd(end) {}

  double read(Scalar type) {
    while (mPos != mEnd && std::isspace(static_cast<unsigned char>(*mPos))) ++mPos;
    if (mPos == mEnd) throw BodyError{"the file ends early (truncated)"};
    const char* start = mPos;
    while (mPos != mEnd && !std::isspace(static_cast<unsigned char>(*mPos))) ++mPos;
    double v = 0.0;
    const auto [end, ec] = std::from_chars(start, mPos, v);
    const ScalarInfo& t = info(type);
    const bool integral =
        !isInteger(type) || (v == std::floor(v) && v >= t.lowest && v <= t.highest);
    if (ec != std::errc() || end != mPos || !integral) {
      throw BodyError{"'" + std::string(start, mPos) + "' is not of type " + std::string(t.name)};
    }
    return v;
  }

  void skip(Scalar type, std::uint64_t count) {
    for (std::uint64_t i = 0; i < count; ++i) read(type);
  }

 private:
  const char* mPos;
  const char* mEnd;
};

// --- elements ----------------------------------------------------------------------------------

/// Where the properties of a vertex row go.
struct VertexLayout {
  enum Slot { kX, kY, kZ, kNx, kNy, kNz, kU, kV, kRed, kGreen, kBlue, kSlots };
  std::vector<int> slotOf;  // per property: a Slot, or -1 to skip
  bool normals = false, uvs = false, colors = false;
  Scalar colorType[3] = {Scalar::UInt8, Scalar::UInt8, Scalar::UInt8};

  VertexLayout(const Element& e, const std::string& path) : slotOf(e.properties.size(), -1) {
    auto group = [&](std::initializer_list<std::string_view> names, int first) {
      int slot = first;
      std::vector<int> found;
      for (std::string_view n : names) {
        const int i = e.find(n);
        if (i < 0 || e.properties[i].isList) return false;
        found.push_back(i);
      }
      for (int i : found) slotOf[i] = slot++;
      return true;
    };
    if (!group({"x", "y", "z"}, kX)) {
      throw plyError(path, "the vertex element has no scalar properties x y z");
    }
    normals = group({"nx", "ny", "nz"}, kNx);
    uvs = group({"u", "v"}, kU) || group({"s", "t"}, kU) || group({"texture_u", "texture_v"}, kU);
    colors = group({"red", "green", "blue"}, kRed);
    if (colors) {
      for (int c = 0; c < 3; ++c) {
        colorType[c] = e.properties[e.find(c == 0 ? "red" : c == 1 ? "green" : "blue")].type;
      }
    }
  }
};

/// A colour channel: integers 0..255 as they are, floats 0..1 scaled to 0..255.
std::uint8_t colorChannel(double v, Scalar type) {
  if (isInteger(type)) {
    if (v < 0.0 || v > 255.0) {
      throw BodyError{"colour " + std::to_string(v) + " is outside 0..255"};
    }
    return static_cast<std::uint8_t>(v);
  }
  if (!std::isfinite(v)) throw BodyError{"colour is not finite"};
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

template <typename Reader>
void skipProperty(Reader& in, const Property& p) {
  if (!p.isList) {
    in.skip(p.type, 1);
    return;
  }
  const double count = in.read(p.countType);
  if (count < 0.0) throw BodyError{"list " + p.name + " has a negative length"};
  in.skip(p.type, static_cast<std::uint64_t>(count));
}

template <typename Reader>
void readVertex(Reader& in, const Element& e, const VertexLayout& layout, Mesh& mesh) {
  double slot[VertexLayout::kSlots] = {};
  for (std::size_t i = 0; i < e.properties.size(); ++i) {
    if (layout.slotOf[i] < 0) {
      skipProperty(in, e.properties[i]);
    } else {
      slot[layout.slotOf[i]] = in.read(e.properties[i].type);
    }
  }
  using L = VertexLayout;
  mesh.positions.emplace_back(float(slot[L::kX]), float(slot[L::kY]), float(slot[L::kZ]));
  if (!mesh.positions.back().allFinite()) throw BodyError{"its position is not finite"};
  if (layout.normals) {
    mesh.normals.emplace_back(float(slot[L::kNx]), float(slot[L::kNy]), float(slot[L::kNz]));
    if (!mesh.normals.back().allFinite()) throw BodyError{"its normal is not finite"};
  }
  if (layout.uvs) {
    mesh.uvs.emplace_back(float(slot[L::kU]), float(1.0 - slot[L::kV]));
    if (!mesh.uvs.back().allFinite()) throw BodyError{"its texture coordinate is not finite"};
  }
  if (layout.colors) {
    mesh.colors.push_back({colorChannel(slot[L::kRed], layout.colorType[0]),
                           colorChannel(slot[L::kGreen], layout.colorType[1]),
                           colorChannel(slot[L::kBlue], layout.colorType[2])});
  }
}

/// Reads one face row; its polygon becomes a fan of triangles around its first vertex.
template <typename Reader>
void readFace(Reader& in, const Element& e, int indexProperty, std::uint64_t vertexCount,
              Mesh& mesh) {
  for (int i = 0; i < static_cast<int>(e.properties.size()); ++i) {
    const Property& p = e.properties[i];
    if (i != indexProperty) {
      skipProperty(in, p);
      continue;
    }
    const double n = in.read(p.countType);
    if (n < 3.0) {
      throw BodyError{"it has " + std::to_string(static_cast<long long>(n)) +
                      " vertices; a face needs at least 3"};
    }
    std::uint32_t first = 0, previous = 0;
    for (std::uint64_t k = 0; k < static_cast<std::uint64_t>(n); ++k) {
      const double index = in.read(p.type);
      if (!(index >= 0.0 && index < static_cast<double>(vertexCount))) {
        throw BodyError{"it indexes vertex " + std::to_string(static_cast<long long>(index)) +
                        " of " + std::to_string(vertexCount)};
      }
      const auto v = static_cast<std::uint32_t>(index);
      if (k == 0) first = v;
      if (k >= 2) mesh.indices.insert(mesh.indices.end(), {first, previous, v});
      previous = v;
    }
  }
}

/// Runs `readRow` for each row of `e`, naming the file, element and row in its errors.
template <typename ReadRow>
void forEachRow(const Element& e, const std::string& path, ReadRow&& readRow) {
  std::uint64_t row = 0;
  try {
    for (; row < e.count; ++row) readRow();
  } catch (const BodyError& error) {
    throw plyError(path, e.name + " " + std::to_string(row) + " of " + std::to_string(e.count) +
                             ": " + error.what);
  }
}

template <typename Reader>
Mesh readBody(Reader& in, const Header& h, const std::string& path) {
  const auto vertices = std::find_if(h.elements.begin(), h.elements.end(),
                                     [](const Element& e) { return e.name == "vertex"; });
  if (vertices == h.elements.end()) throw plyError(path, "has no vertex element");
  if (vertices->count > std::numeric_limits<std::uint32_t>::max()) {
    throw plyError(path, "has more vertices than 32-bit indices can address");
  }
  // checkCountsFitFile() bounded the counts by the file size: reserving is safe.
  Mesh mesh;
  for (const Element& e : h.elements) {
    if (e.name == "vertex") {
      const VertexLayout layout(e, path);
      mesh.positions.reserve(e.count);
      if (layout.normals) mesh.normals.reserve(e.count);
      if (layout.uvs) mesh.uvs.reserve(e.count);
      if (layout.colors) mesh.colors.reserve(e.count);
      forEachRow(e, path, [&] { readVertex(in, e, layout, mesh); });
    } else if (e.name == "face") {
      const Property* list = faceIndexList(e);
      if (!list || !isInteger(list->type)) {
        throw plyError(path, "the face element has no integer list vertex_indices");
      }
      const int indexProperty = static_cast<int>(list - e.properties.data());
      mesh.indices.reserve(3 * e.count);
      forEachRow(e, path, [&] { readFace(in, e, indexProperty, vertices->count, mesh); });
    } else if (!e.properties.empty()) {  // rows without properties hold no bytes
      forEachRow(e, path, [&] {
        for (const Property& p : e.properties) skipProperty(in, p);
      });
    }
  }
  return mesh;
}

// --- writing -----------------------------------------------------------------------------------

template <typename T>
void putLittleEndian(std::string& out, T value) {
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  if (hostIsBigEndian()) std::reverse(b, b + sizeof(T));
  out.append(b, sizeof(T));
}

}  // namespace

Mesh readPly(const std::string& path) {
  const std::string data = readFileBytes(path, "PLY file '" + path + "'");
  const Header h = parseHeader(data, path);
  const std::size_t bodyBytes = data.size() - h.bodyOffset;
  checkCountsFitFile(h, bodyBytes, path);
  const char* begin = data.data() + h.bodyOffset;
  const char* end = data.data() + data.size();
  if (h.format == Format::Ascii) {
    AsciiReader in(begin, end);
    return readBody(in, h, path);
  }
  BinaryReader in(begin, end, h.format == Format::BinaryBigEndian);
  return readBody(in, h, path);
}

void writePly(const std::string& path, const Mesh& mesh, const std::string& comment) {
  const std::string problem = mesh.inconsistency();
  if (!problem.empty()) throw PreconditionError("writePly '" + path + "': " + problem);
  if (comment.find_first_of("\r\n") != std::string::npos) {
    throw PreconditionError("writePly '" + path + "': the comment must be one line");
  }
  const bool normals = mesh.hasNormals(), uvs = mesh.hasUvs(), colors = mesh.hasColors();
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\n";
  if (!comment.empty()) header << "comment " << comment << "\n";
  header << "element vertex " << mesh.positions.size()
         << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) header << "property float nx\nproperty float ny\nproperty float nz\n";
  if (uvs) header << "property float s\nproperty float t\n";
  if (colors) header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header << "element face " << mesh.triangleCount()
         << "\nproperty list uchar uint vertex_indices\nend_header\n";
  std::string out = header.str();
  const std::size_t vertexBytes = 12 + (normals ? 12 : 0) + (uvs ? 8 : 0) + (colors ? 3 : 0);
  out.reserve(out.size() + mesh.positions.size() * vertexBytes + mesh.triangleCount() * 13);
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    for (int a = 0; a < 3; ++a) putLittleEndian(out, mesh.positions[i][a]);
    if (normals) {
      for (int a = 0; a < 3; ++a) putLittleEndian(out, mesh.normals[i][a]);
    }
    if (uvs) {
      putLittleEndian(out, mesh.uvs[i].x());
      putLittleEndian(out, 1.0f - mesh.uvs[i].y());  // PLY's t runs up the texture
    }
    if (colors) out.append(reinterpret_cast<const char*>(mesh.colors[i].data()), 3);
  }
  for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
    out.push_back(char{3});
    for (int c = 0; c < 3; ++c) putLittleEndian(out, mesh.indices[3 * t + c]);
  }
  writeTextAtomic(path, out);  // binary-safe: the bytes as they are
}

}  // namespace geomr
