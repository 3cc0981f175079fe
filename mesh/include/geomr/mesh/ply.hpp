#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace geomr {

/// An indexed triangle mesh, world frame, metres.
///
/// Triangles are wound counter-clockwise seen from outside (the side the sensor saw), so
/// `(b - a) x (c - a)` points away from the surface towards free space. `colors` is empty or has
/// one RGB colour per vertex.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::vector<std::array<std::uint8_t, 3>> colors;

  bool hasColors() const { return !colors.empty() && colors.size() == vertices.size(); }
  bool empty() const { return triangles.empty(); }
};

/// Writes `mesh` as a binary little-endian PLY (float x y z, uchar red green blue when the mesh
/// has colours; faces as uchar count + uint vertex indices) atomically: to a temporary file
/// beside `path`, then renamed over it. Throws InputError when writing fails and
/// PreconditionError when a triangle indexes a vertex that does not exist.
void writePly(const std::string& path, const TriangleMesh& mesh);

/// Reads a binary little-endian PLY (as writePly() and Open3D write them): vertex x y z of any
/// scalar type, optional uchar red green blue, other vertex properties skipped; faces as a list
/// of 3 indices. Throws InputError naming the file and what was expected otherwise (ASCII or
/// big-endian files, polygons that are not triangles, indices out of range, truncation).
TriangleMesh readPly(const std::string& path);

}  // namespace geomr
