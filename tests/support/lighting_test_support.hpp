#pragma once
// Helpers of the lighting tests that need the renderer's scene types.

#include <cmath>
#include <memory>

#include <Eigen/Geometry>

#include "geomr/lighting/renderer.hpp"
#include "geomr/mesh/mesh.hpp"

namespace geomr::test {

/// The virtual plane z = `z` (camera frame, metres) facing the camera (normal -z), `size` metres
/// wide.
inline SceneObject facingPlane(float z, float size, const Material& m) {
  SceneObject o;
  o.mesh = std::make_shared<Mesh>(makePlane({size, size}));
  o.objectToWorld.topLeftCorner<3, 3>() =
      Eigen::AngleAxisf(static_cast<float>(-M_PI / 2), Eigen::Vector3f::UnitX()).toRotationMatrix();
  o.objectToWorld(2, 3) = z;
  o.material = m;
  return o;
}

}  // namespace geomr::test
