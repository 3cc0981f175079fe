#pragma once
// Cube shadow maps of point lights (docs/design.md section 7, "Shadows across worlds"), private
// to the renderer. Every shadowed point light owns two cubes of one depth cube-map array: cube
// 2 k + 0 holds the virtual casters and the manipulated real cells, cube 2 k + 1 the original
// real geometry, as the two layers of a directional or spot light. A cube stores, per texel, the
// distance from the light to the nearest caster over the light's range (linear, so texels of
// neighbouring faces hold the same quantity and seamless filtering across a face edge compares
// like with like). The casters are drawn once per layer into all six faces by a geometry shader
// (shadow_cube.geom, shadow_cube.frag); lighting.frag reads them through point_shadow.glsl.

#include <vector>

#include <Eigen/Core>

#include "geomr/gl/gl.hpp"
#include "geomr/lighting/light.hpp"

namespace geomr {

class PointShadowMaps {
 public:
  /// `faceSize`: texels per side of a cube face (>= 16). Needs a current GL context. Throws
  /// PreconditionError on a bad size, geomr::Error when the shaders do not build.
  explicit PointShadowMaps(int faceSize);

  /// Makes room for two cubes per shadowed point light of `lights`, at most `maxLights` of
  /// them. The storage only grows (it is reallocated, losing its contents), so call it before
  /// the frame's first beginCube().
  void reserve(const std::vector<Light>& lights, int maxLights);

  /// Binds the layered framebuffer and its viewport with cube `cube` as target, clears that
  /// cube (distance = range everywhere) and sets the six face views out to `range` (metres) on
  /// both programs. Throws PreconditionError when `cube` was not reserved.
  void beginCube(int cube, float range);

  /// Programs for the casters: shadow_mesh.vert (virtual meshes) and shadow_real.vert (the real
  /// grid), each with the cube geometry and fragment stages. Their matrix uniform
  /// (uLightClipFromObject, uLightClipFromCamera) takes the light-centred frame: lightFrame().
  const gl::Program& meshProgram() const { return mMesh; }
  const gl::Program& realProgram() const { return mReal; }

  /// Camera frame to the light-centred frame of the light at camera-frame `position` (a
  /// translation: the cube faces are aligned with the camera axes).
  static Eigen::Matrix4f lightFrame(const Eigen::Vector3f& position);

  /// Normal offset of a receiver per metre of distance to the light: one texel at a face's
  /// centre, where texels are widest (lighting.frag's shadowLookup scales it by the distance and
  /// by 3 - 2 cos at incidence angle theta, as for spot lights). The PCF taps reach up to two
  /// texels (one step and the bilinear footprint), over which a plane's distance changes by
  /// 2 d texel tan(theta); an offset o lifts the receiver o / cos(theta) above it along the ray,
  /// enough while o >= 2 d texel sin(theta), which 1 x (3 - 2 cos(theta)) is at every theta.
  float normalOffsetPerMetre() const;

  /// Binds the cube-map array to `unit` and sets point_shadow.glsl's uniforms of `lighting`.
  void bind(const gl::Program& lighting, GLuint unit) const;

 private:
  int mFaceSize;
  int mCubes = 0;  ///< capacity of mMaps, cubes
  gl::Texture mMaps;
  gl::Framebuffer mFbo;
  gl::Program mMesh, mReal;
};

}  // namespace geomr
