// Procedural primitives and mesh validation.

#include "geomr/mesh/mesh.hpp"

#include <cmath>

#include "geomr/core/error.hpp"

namespace geomr {

namespace {
constexpr float kPi = 3.14159265358979f;

/// Two triangles per cell of a (rows + 1) x (columns + 1) vertex grid stored row by row.
void appendGridTriangles(Mesh& m, int rows, int columns) {
  const int row = columns + 1;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      const std::uint32_t a = r * row + c, b = a + row;
      m.indices.insert(m.indices.end(), {a, b, a + 1, a + 1, b, b + 1});
    }
  }
}

}  // namespace

Eigen::AlignedBox3f Mesh::bounds() const {
  Eigen::AlignedBox3f b;
  for (const auto& p : positions) b.extend(p);
  return b;
}

std::string Mesh::inconsistency() const {
  const std::size_t n = positions.size();
  auto perVertex = [n](std::size_t size, const char* what) {
    return size == 0 || size == n ? std::string()
                                  : std::string(what) + " count " + std::to_string(size) +
                                        " is neither 0 nor the vertex count " + std::to_string(n);
  };
  for (const std::string& s : {perVertex(normals.size(), "normal"), perVertex(uvs.size(), "uv"),
                               perVertex(colors.size(), "colour")}) {
    if (!s.empty()) return s;
  }
  if (indices.size() % 3) {
    return "index count " + std::to_string(indices.size()) + " is not a multiple of 3";
  }
  for (std::size_t i = 0; i < indices.size(); ++i) {
    if (indices[i] >= n) {
      return "triangle " + std::to_string(i / 3) + " indexes vertex " + std::to_string(indices[i]) +
             " of " + std::to_string(n);
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!positions[i].allFinite()) return "vertex " + std::to_string(i) + " is not finite";
    if (!normals.empty() && !normals[i].allFinite()) {
      return "normal " + std::to_string(i) + " is not finite";
    }
    if (!uvs.empty() && !uvs[i].allFinite()) return "uv " + std::to_string(i) + " is not finite";
  }
  return {};
}

void Mesh::validate(const std::string& what) const {
  const std::string problem = inconsistency();
  if (!problem.empty()) throw InputError(what + ": " + problem);
}

void computeVertexNormals(Mesh& mesh) {
  const std::size_t n = mesh.positions.size();
  for (std::size_t i = 0; i < mesh.indices.size(); ++i) {
    if (mesh.indices[i] >= n) {
      throw PreconditionError("computeVertexNormals: triangle " + std::to_string(i / 3) +
                              " indexes vertex " + std::to_string(mesh.indices[i]) + " of " +
                              std::to_string(n) + " (validate the mesh first)");
    }
  }
  mesh.normals.assign(n, Eigen::Vector3f::Zero());
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const auto a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
    // Cross product length = twice the area: area weighting for free.
    const Eigen::Vector3f n =
        (mesh.positions[b] - mesh.positions[a]).cross(mesh.positions[c] - mesh.positions[a]);
    mesh.normals[a] += n;
    mesh.normals[b] += n;
    mesh.normals[c] += n;
  }
  for (auto& n : mesh.normals) {
    const float len = n.norm();
    n = len > 0.0f ? Eigen::Vector3f(n / len) : Eigen::Vector3f(0.0f, -1.0f, 0.0f);
  }
}

Mesh makeSphere(float radius, int segments, int rings) {
  if (!(radius > 0.0f) || segments < 3 || rings < 2) {
    throw PreconditionError("makeSphere: radius > 0, segments >= 3, rings >= 2 required");
  }
  Mesh m;
  for (int r = 0; r <= rings; ++r) {
    const float theta = kPi * r / rings;  // from +y... polar angle
    for (int s = 0; s <= segments; ++s) {
      const float phi = 2.0f * kPi * s / segments;
      const Eigen::Vector3f n(std::sin(theta) * std::cos(phi), std::cos(theta),
                              std::sin(theta) * std::sin(phi));
      m.positions.push_back(radius * n);
      m.normals.push_back(n);
      m.uvs.emplace_back(static_cast<float>(s) / segments, static_cast<float>(r) / rings);
    }
  }
  appendGridTriangles(m, rings, segments);
  return m;
}

Mesh makeBox(const Eigen::Vector3f& size) {
  if (!(size.minCoeff() > 0.0f)) throw PreconditionError("makeBox: edge lengths must be > 0");
  Mesh m;
  const Eigen::Vector3f h = 0.5f * size;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      Eigen::Vector3f n = Eigen::Vector3f::Zero();
      n[axis] = static_cast<float>(sign);
      const Eigen::Vector3f u = Eigen::Vector3f::Unit((axis + 1) % 3);
      const Eigen::Vector3f v = Eigen::Vector3f::Unit((axis + 2) % 3);
      const auto base = static_cast<std::uint32_t>(m.positions.size());
      for (int j = 0; j < 4; ++j) {
        const float su = (j == 1 || j == 2) ? 1.0f : -1.0f, sv = j >= 2 ? 1.0f : -1.0f;
        m.positions.push_back(n.cwiseProduct(h) + su * u.cwiseProduct(h) + sv * v.cwiseProduct(h));
        m.normals.push_back(n);
        m.uvs.emplace_back(0.5f * (su + 1.0f), 0.5f * (sv + 1.0f));
      }
      m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
    }
  }
  return m;
}

Mesh makePlane(const Eigen::Vector2f& size) {
  if (!(size.minCoeff() > 0.0f)) throw PreconditionError("makePlane: size must be > 0");
  Mesh m;
  const float hx = 0.5f * size.x(), hz = 0.5f * size.y();
  const Eigen::Vector2f c[4] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
  for (const auto& p : c) {
    m.positions.emplace_back(p.x() * hx, 0.0f, p.y() * hz);
    m.normals.emplace_back(0.0f, -1.0f, 0.0f);
    m.uvs.emplace_back(0.5f * (p.x() + 1.0f), 0.5f * (p.y() + 1.0f));
  }
  m.indices = {0, 1, 2, 0, 2, 3};
  return m;
}

Mesh makeTorus(float majorRadius, float minorRadius, int segments, int sides) {
  if (!(majorRadius > minorRadius) || !(minorRadius > 0.0f) || segments < 3 || sides < 3) {
    throw PreconditionError("makeTorus: major > minor > 0, segments and sides >= 3 required");
  }
  Mesh m;
  for (int i = 0; i <= segments; ++i) {
    const float u = 2.0f * kPi * i / segments;
    const Eigen::Vector3f radial(std::cos(u), 0.0f, std::sin(u));
    for (int j = 0; j <= sides; ++j) {
      const float v = 2.0f * kPi * j / sides;
      const Eigen::Vector3f n = std::cos(v) * radial + std::sin(v) * Eigen::Vector3f::UnitY();
      m.positions.push_back(majorRadius * radial + minorRadius * n);
      m.normals.push_back(n);
      m.uvs.emplace_back(static_cast<float>(i) / segments, static_cast<float>(j) / sides);
    }
  }
  appendGridTriangles(m, segments, sides);
  return m;
}

}  // namespace geomr
