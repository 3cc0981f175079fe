#pragma once
// Writing meshes for other tools: PLY (ply.hpp), Wavefront OBJ and binary glTF 2.0, chosen by
// the file's extension. Every writer is atomic: a temporary file beside the target, renamed
// over it when complete (writeTextAtomic()). Positions are written as the mesh holds them
// (metres, in its producer's frame: GeoMR's world frame for a fused mesh, y down), with no
// change of axes.

#include <optional>
#include <string>

#include "geomr/mesh/mesh.hpp"

namespace geomr {

/// The mesh file formats GeoMR writes.
enum class MeshFileFormat { Ply, Obj, Glb };

/// The format named by `path`'s extension (`.ply`, `.obj`, `.glb`, any case); nullopt for any
/// other extension.
std::optional<MeshFileFormat> meshFileFormatOf(const std::string& path);

/// Writes `mesh` as a Wavefront OBJ: a `# comment` line, `v x y z` (followed by `r g b` in 0..1
/// when it has colours, the extension MeshLab, Open3D and tinyobjloader read), `vt u v` (v up the
/// texture) when it has uvs, `vn` when it has normals, and one `f` per triangle (1-based,
/// counter-clockwise seen from outside). Floats with 9 significant digits (exact for float).
/// Throws PreconditionError when the mesh is inconsistent (Mesh::inconsistency()) or the comment
/// is not one line, InputError when writing fails.
void writeObj(const std::string& path, const Mesh& mesh,
              const std::string& comment = "GeoMR mesh, metres");

/// Writes `mesh` as binary glTF 2.0 (`.glb`): one node, one mesh, one triangle primitive with
/// POSITION (float, with its bounds), NORMAL, TEXCOORD_0 (rows from the top, as glTF's) and
/// COLOR_0 (float RGB, linear: the 8-bit colours are sRGB-decoded, glTF 2.0 section 3.7.2.1)
/// when the mesh has them, and 32-bit indices. A mesh without triangles gives a scene without
/// nodes. `generator` goes to asset.generator. Throws as writeObj().
void writeGlb(const std::string& path, const Mesh& mesh, const std::string& generator = "GeoMR");

/// Writes `mesh` in the format of `path`'s extension (writePly(), writeObj(), writeGlb(), with
/// `comment` as the PLY/OBJ comment and the glTF generator). Throws PreconditionError for an
/// extension meshFileFormatOf() does not know, else as the writer.
void writeMesh(const std::string& path, const Mesh& mesh, const std::string& comment);

}  // namespace geomr
