#pragma once
// The fitted LTC table (geomr/lighting/ltc.hpp) on the GPU for shaders/ltc.glsl (private).

#include "geomr/gl/gl.hpp"

namespace geomr {

/// A kTableSize^2 RGBA32F array texture of two layers, linear filtering, clamped: layer 0 the
/// entries (m00, m02, m20, m22) of M^-1, layer 1 (norm, fresnel, 0, 0); x: sqrt(1 - n.v),
/// y: perceptual roughness.
class LtcTextures {
 public:
  LtcTextures();  ///< uploads the table; needs a current GL context
  /// Binds the table to `unit` and sets uLtc.
  void bind(const gl::Program& p, GLuint unit) const;

 private:
  gl::Texture mTable;
};

}  // namespace geomr
