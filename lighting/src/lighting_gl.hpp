#pragma once
// GL-level pieces of the lighting module (private).

#include <string_view>

#include "geomr/gl/gl.hpp"
#include "geomr/lighting/light.hpp"

namespace geomr {
namespace gl {
/// The shader files of lighting/shaders/ (generated at build time).
std::string_view lightingShaderSource(std::string_view file);
}  // namespace gl

/// Prefiltered environment cube maps and the DFG table on the GPU (EnvironmentMaps layout,
/// which is the IBL module's PrefilteredEnvironment layout).
class EnvironmentTextures {
 public:
  EnvironmentTextures();
  /// Throws PreconditionError on empty or non-square faces or a DFG table that is not CV_32FC3.
  void upload(const EnvironmentMaps& maps);
  /// Binds the maps (or 1 x 1 black stand-ins when `use` is false) and sets the uniforms.
  void bind(const gl::Program& p, GLuint specularUnit, GLuint irradianceUnit, GLuint dfgUnit,
            bool use) const;

 private:
  gl::Texture mSpecular, mIrradiance, mDfg;
  gl::Texture mBlackCube, mBlack2D;
  int mSpecularLevels = 1;
  bool mHasMaps = false;
};

}  // namespace geomr
