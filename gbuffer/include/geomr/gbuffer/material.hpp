#pragma once
// PBR material parameters (docs/design.md section 6, thesis Table 3.1).

#include <string>

#include <Eigen/Core>

namespace geomr {

/// Material of a virtual object or a real surface. Colours are linear RGB in [0, 1].
struct Material {
  Eigen::Vector3f baseColor{0.8f, 0.8f, 0.8f};  ///< C; real surfaces: multiplies the camera colour
  float roughness = 0.5f;              ///< perceptual roughness in [0, 1] (GGX alpha = roughness^2)
  float reflectance = 0.5f;            ///< R in [0, 1]: f0 = 0.16 R^2 for dielectrics (0.5 -> 4 %)
  float metalness = 0.0f;              ///< M in [0, 1]
  std::string baseColorMap;            ///< optional sRGB texture file (virtual objects)
  Eigen::Vector2f tiling{1.0f, 1.0f};  ///< uv scale of the texture maps
  Eigen::Vector2f offset{0.0f, 0.0f};  ///< uv offset of the texture maps

  /// Throws PreconditionError naming `what` unless every value is finite and in range.
  void validate(const std::string& what) const;

  /// f0 = 0.16 R^2 (1 - M) + C M (docs/design.md section 6, thesis Eq. 3.1).
  Eigen::Vector3f f0() const;
  /// Diffuse albedo A = C (1 - M) (thesis Eq. 3.2).
  Eigen::Vector3f diffuseAlbedo() const;
};

}  // namespace geomr
