#include "geomr/lighting/light.hpp"

#include <cmath>
#include <string>

#include "geomr/core/error.hpp"

namespace geomr {

void Light::validate(const char* what) const {
  auto fail = [&](const std::string& why) {
    throw PreconditionError(std::string(what) + ": " + why);
  };
  if (!color.allFinite() || color.minCoeff() < 0.0f) fail("colour must be finite and >= 0");
  if (!std::isfinite(intensity) || intensity < 0.0f) fail("intensity must be finite and >= 0");
  if (type != Type::Point && !(direction.norm() > 1e-6f)) fail("direction must be non-zero");
  if (type != Type::Directional) {
    if (!position.allFinite()) fail("position must be finite");
    if (!(range > 0.0f) || !std::isfinite(range)) fail("range must be > 0");
  }
  if (type == Type::Area && !(size.minCoeff() > 0.0f && size.allFinite())) {
    fail("area light size must be > 0");
  }
  if (type == Type::Spot &&
      !(innerAngle >= 0.0f && innerAngle < outerAngle && outerAngle < 1.5707f)) {
    fail("spot angles must satisfy 0 <= inner < outer < pi/2");
  }
}

}  // namespace geomr
