#pragma once
// GL-level state of a GBuffer, for the lighting module. Includes GL headers (gl.hpp).

#include <map>
#include <memory>
#include <vector>

#include "geomr/gbuffer/gbuffer.hpp"
#include "geomr/gl/gl.hpp"

namespace geomr {

namespace gl {
/// The shader files of gbuffer/shaders/ (generated at build time).
std::string_view gbufferShaderSource(std::string_view file);
}  // namespace gl

/// A mesh uploaded to the GPU: interleaved position (3), normal (3), uv (2) floats.
struct GpuMesh {
  gl::VertexArray vao;
  gl::Buffer vertices, indices;
  GLsizei indexCount = 0;
  void draw() const;
};

/// GPU copies of meshes, keyed by the mesh object; entries of meshes that are gone are dropped.
class MeshCache {
 public:
  const GpuMesh& get(const std::shared_ptr<const Mesh>& mesh);
  void prune();

 private:
  struct Entry {
    std::weak_ptr<const Mesh> mesh;
    GpuMesh gpu;
  };
  std::map<const Mesh*, Entry> mEntries;
};

/// Texture units the real_surface.glsl samplers are bound to.
constexpr GLuint kUnitRealDepth = 0, kUnitRealNormal = 1, kUnitCameraColor = 2, kUnitRegions = 3;

struct GBufferState {
  GlContext* context = nullptr;
  CameraIntrinsics k;
  ClipRange range;
  Eigen::Matrix4f clipFromCamera;
  int width = 0, height = 0;

  gl::Texture gb1, gb2, gb3, depth, coverage, zbuffer;
  gl::Framebuffer fbo;
  gl::Texture realDepth, realNormal, cameraColor, regions;
  std::vector<Eigen::Vector4f> regionColorRoughness, regionParams;
  gl::Program realProgram, virtualProgram;
  gl::VertexArray emptyVao;
  MeshCache meshes;
  std::map<std::string, gl::Texture> textures;  ///< base colour maps by file

  /// Binds the real-surface textures to their units and sets the uniforms of real_surface.glsl
  /// and common.glsl (intrinsics, depth mapping, region materials) on `program` (in use).
  void bindRealSurfaces(const gl::Program& program) const;
};

}  // namespace geomr
