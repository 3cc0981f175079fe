#pragma once
// The differential G-Buffer (docs/design.md section 6, thesis Section 3.1.2): real surfaces from
// the conditioned RGB-D frame and virtual objects in one deferred-shading buffer.
//
// Layout (Frostbite style):
//   GB1 RGBA8  RGB = octahedral normal (12 + 12 bits), A = perceptual roughness
//   GB2 RGBA8  RGB = diffuse albedo, A = material id / 255 (0 empty, 1..63 real region + 1,
//              64..255 virtual object + 64)
//   GB3 RGBA8  RGB = f0, A = ambient occlusion
//   depth R32F camera z in metres (0 = empty), plus a coverage R8 target: the virtual object's
//              share of the pixel after soft occlusion (0 on real surfaces).
// Everything is in the OpenCV camera frame of the output image (x right, y down, z forward).

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/gbuffer/gl_camera.hpp"
#include "geomr/gbuffer/material.hpp"
#include "geomr/mesh/mesh.hpp"

namespace geomr {

class GlContext;
struct GBufferTextures;  // gbuffer_textures.hpp (GL-level)
namespace gl {
class MeshCache;  // gl/mesh_cache.hpp
class Program;    // gl/gl.hpp
}  // namespace gl

/// Material ids stored in GB2.a.
constexpr int kMaxRealRegions = 63;
constexpr int kFirstVirtualMaterialId = 64;
constexpr int kMaxVirtualObjects = 192;

/// The real world of one frame, in the output camera's pixel grid.
struct RealSurfaceInput {
  cv::Mat depth;    ///< CV_32FC1 metres along the optical axis, 0 = invalid (conditioned depth)
  cv::Mat normals;  ///< CV_32FC3 unit normals, camera frame; (0, 0, 0) = unknown (faces camera)
  cv::Mat color;    ///< CV_8UC3 RGB, sRGB-encoded camera image
  cv::Mat regions;  ///< optional CV_8UC1: material region per pixel (0 = default), < 63
};

/// Material of a real region. `relight` false: shadow-only differential rendering (thesis
/// Algorithm 4.8) in the lighting pass; true: full PBR shading with albedo = camera x base colour.
struct RealMaterial {
  Material material{Eigen::Vector3f(1.0f, 1.0f, 1.0f), 0.8f, 0.5f, 0.0f, {}, {1, 1}, {0, 0}};
  bool relight = false;
};

/// One virtual object to rasterise.
struct VirtualDraw {
  std::shared_ptr<const Mesh> mesh;
  Eigen::Matrix4f objectToCamera = Eigen::Matrix4f::Identity();  ///< object -> camera (OpenCV)
  Material material;
};

/// The G-Buffer read back to the CPU (for AOVs and tests).
struct GBufferImages {
  cv::Mat normal;      ///< CV_32FC3 decoded unit normals (0 where empty)
  cv::Mat roughness;   ///< CV_32FC1
  cv::Mat albedo;      ///< CV_8UC3 linear albedo x 255
  cv::Mat materialId;  ///< CV_8UC1
  cv::Mat f0;          ///< CV_8UC3 linear f0 x 255
  cv::Mat depth;       ///< CV_32FC1 metres, 0 = empty
  cv::Mat coverage;    ///< CV_32FC1 virtual coverage in [0, 1]
};

/// Octahedral 24-bit normal encoding of GB1 (CPU mirror of the shader code): 12 bits per
/// octahedral coordinate; the angular error is below 0.03 degrees.
std::array<std::uint8_t, 3> encodeNormal24(const Eigen::Vector3f& n);
Eigen::Vector3f decodeNormal24(const std::array<std::uint8_t, 3>& rgb);

/// The G-Buffer of one output camera, owning its GL targets and the uploaded real-surface
/// textures.
class GBuffer {
 public:
  /// `k`: intrinsics of the output image (no distortion). `meshes`: where the GPU copies of the
  /// drawn meshes live, shared with the owner's other passes (the renderer's shadow maps); null:
  /// the G-Buffer keeps its own. Needs a current GlContext. Throws PreconditionError on
  /// distorted intrinsics or a clip range without 0 < near < far.
  GBuffer(GlContext& context, const CameraIntrinsics& k, const ClipRange& range = {},
          std::shared_ptr<gl::MeshCache> meshes = nullptr);
  ~GBuffer();
  GBuffer(const GBuffer&) = delete;
  GBuffer& operator=(const GBuffer&) = delete;

  const CameraIntrinsics& intrinsics() const;

  /// Uploads the real surfaces and their region materials (index = region value; index 0 is the
  /// default material). Throws PreconditionError on wrong sizes or types or > 63 regions.
  void setRealSurfaces(const RealSurfaceInput& real, const std::vector<RealMaterial>& materials);
  /// Clears the G-Buffer, writes the real surfaces, then rasterises `objects` depth-tested
  /// against the real depth (the occlusion), with the soft edge saturate((real - z) / softEdge).
  void fill(const std::vector<VirtualDraw>& objects, float softEdgeMetres = 0.01f);
  /// Reads the G-Buffer back (blocking).
  GBufferImages download() const;

  /// For passes that read the G-Buffer on the GPU (gbuffer_textures.hpp): its targets' names.
  GBufferTextures textures() const;
  /// Binds the real-surface textures of the last setRealSurfaces() to kUnitRealDepth ..
  /// kUnitRegions and sets the uniforms of real_surface.glsl and common.glsl (intrinsics, depth
  /// mapping, region materials) on `program`, which includes them.
  void bindRealSurfaces(const gl::Program& program) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
