#pragma once
// PLY mesh files (Greg Turk's polygon file format, as Paul Bourke documents it): GeoMR's one
// reader and one writer, used by `geomr fuse`, loadMesh() and the tests.

#include <string>

#include "geomr/mesh/mesh.hpp"

namespace geomr {

/// Reads a PLY file into a Mesh, its attributes as the file holds them (no normals computed).
/// - Formats: ascii, binary_little_endian and binary_big_endian 1.0; properties of every PLY
///   scalar type (char/int8, uchar/uint8, short/int16, ushort/uint16, int/int32, uint/uint32,
///   float/float32, double/float64).
/// - Element `vertex`: x y z (required); nx ny nz; texture coordinates u v, s t or texture_u
///   texture_v (v runs up the texture in PLY: stored as 1 - v, rows from the top); red green blue
///   (integer types 0..255, float types 0..1). A group is read when all its properties are
///   present; other properties are skipped.
/// - Element `face`: the list property vertex_indices (or vertex_index) of an integer type;
///   polygons of more than 3 vertices become triangle fans (right for convex polygons).
/// - Other elements and properties are skipped.
/// Throws InputError naming the file and what was expected when it cannot be read, its header is
/// malformed, its element counts need more bytes than the file holds (checked before anything is
/// allocated), it ends early, a value is not a number of its type, a position, normal or texture
/// coordinate is not finite, a colour is out of range, or a face has fewer than 3 vertices or
/// indexes a vertex that does not exist.
Mesh readPly(const std::string& path);

/// Writes `mesh` as a binary little-endian PLY: float x y z, then float nx ny nz when it has
/// normals, float s t (as readPly() reads them) when it has uvs, uchar red green blue when it has
/// colours; faces as a uchar count 3 and uint vertex_indices; `comment` as the header's comment
/// line. Atomic: written to a temporary file beside `path`, then renamed over it. Throws
/// PreconditionError naming the problem when the mesh is inconsistent (Mesh::inconsistency())
/// and InputError when writing fails.
void writePly(const std::string& path, const Mesh& mesh,
              const std::string& comment = "GeoMR mesh, metres");

}  // namespace geomr
