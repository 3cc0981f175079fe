#include "geomr/gbuffer/material.hpp"

#include <cmath>

#include "geomr/core/error.hpp"

namespace geomr {

void Material::validate(const std::string& what) const {
  auto unit = [&](float v, const char* name) {
    if (!std::isfinite(v) || v < 0.0f || v > 1.0f) {
      throw PreconditionError(what + ": " + name + " = " + std::to_string(v) +
                              " (expected a value in [0, 1])");
    }
  };
  for (int i = 0; i < 3; ++i) unit(baseColor[i], "base_color");
  unit(roughness, "roughness");
  unit(reflectance, "reflectance");
  unit(metalness, "metalness");
  if (!tiling.allFinite() || !offset.allFinite()) {
    throw PreconditionError(what + ": tiling and offset must be finite");
  }
}

Eigen::Vector3f Material::f0() const {
  return Eigen::Vector3f::Constant(0.16f * reflectance * reflectance * (1.0f - metalness)) +
         baseColor * metalness;
}

Eigen::Vector3f Material::diffuseAlbedo() const { return baseColor * (1.0f - metalness); }

}  // namespace geomr
