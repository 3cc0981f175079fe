// Meshes on the GPU (mesh_cache.hpp).

#include "geomr/gl/mesh_cache.hpp"

#include <cstdint>
#include <iterator>
#include <vector>

#include "geomr/core/error.hpp"

namespace geomr::gl {

void GpuMesh::draw() const {
  glBindVertexArray(vao.id());
  glDrawElements(GL_TRIANGLES, indexCount, GL_UNSIGNED_INT, nullptr);
}

const GpuMesh& MeshCache::get(const std::shared_ptr<const Mesh>& mesh) {
  auto it = mEntries.find(mesh.get());
  if (it != mEntries.end() && !it->second.mesh.expired()) return it->second.gpu;
  if (!mesh->positions.empty() && (!mesh->hasNormals() || !mesh->hasUvs())) {
    throw PreconditionError("gl::MeshCache: a mesh to draw needs a normal and a uv per vertex");
  }
  std::vector<float> interleaved;
  interleaved.reserve(mesh->positions.size() * 8);
  for (std::size_t i = 0; i < mesh->positions.size(); ++i) {
    const auto& p = mesh->positions[i];
    const auto& n = mesh->normals[i];
    const auto& t = mesh->uvs[i];
    interleaved.insert(interleaved.end(), {p.x(), p.y(), p.z(), n.x(), n.y(), n.z(), t.x(), t.y()});
  }
  Entry e;
  e.mesh = mesh;
  e.gpu.vertices = makeBuffer(interleaved.size() * sizeof(float), interleaved.data());
  e.gpu.indices = makeBuffer(mesh->indices.size() * sizeof(std::uint32_t), mesh->indices.data());
  e.gpu.indexCount = static_cast<GLsizei>(mesh->indices.size());
  GLuint vao = 0;
  glCreateVertexArrays(1, &vao);
  e.gpu.vao = VertexArray(vao);
  glVertexArrayVertexBuffer(vao, 0, e.gpu.vertices.id(), 0, 8 * sizeof(float));
  glVertexArrayElementBuffer(vao, e.gpu.indices.id());
  const GLuint offsets[3] = {0, 3, 6};  // floats: position, normal, uv
  for (GLuint a = 0; a < 3; ++a) {
    glEnableVertexArrayAttrib(vao, a);
    glVertexArrayAttribFormat(vao, a, a == 2 ? 2 : 3, GL_FLOAT, GL_FALSE,
                              offsets[a] * sizeof(float));
    glVertexArrayAttribBinding(vao, a, 0);
  }
  mEntries[mesh.get()] = std::move(e);
  return mEntries[mesh.get()].gpu;
}

void MeshCache::prune() {
  for (auto it = mEntries.begin(); it != mEntries.end();) {
    it = it->second.mesh.expired() ? mEntries.erase(it) : std::next(it);
  }
}

}  // namespace geomr::gl
