#pragma once
// Triangle meshes (mesh/mesh.hpp) on the GPU, shared by the passes that draw them (the G-Buffer
// fill, the shadow maps). GL-level: includes gl.hpp.

#include <map>
#include <memory>

#include "geomr/gl/gl.hpp"
#include "geomr/mesh/mesh.hpp"

namespace geomr::gl {

/// A mesh uploaded to the GPU: interleaved position (attribute 0, 3 floats), normal (1, 3) and uv
/// (2, 2) per vertex, 32-bit indices.
struct GpuMesh {
  VertexArray vao;
  Buffer vertices, indices;
  GLsizei indexCount = 0;
  /// Binds the vertex array and draws the triangles with the program in use.
  void draw() const;
};

/// GPU copies of meshes, keyed by the mesh object: a mesh is uploaded on first use and kept
/// while it lives.
class MeshCache {
 public:
  /// The GPU copy of `mesh` (non-null), uploaded now unless cached. Throws PreconditionError
  /// when the mesh lacks per-vertex normals or uvs (Mesh::hasNormals, hasUvs).
  const GpuMesh& get(const std::shared_ptr<const Mesh>& mesh);
  /// Drops the copies of meshes that no longer exist.
  void prune();

 private:
  struct Entry {
    std::weak_ptr<const Mesh> mesh;
    GpuMesh gpu;
  };
  std::map<const Mesh*, Entry> mEntries;
};

}  // namespace geomr::gl
