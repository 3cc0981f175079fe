#pragma once
// GL-level helpers for cube maps in the layout of cubemap.hpp (for modules that render into or
// sample cube maps: lighting, environment). Includes the GL declarations, like gbuffer/gl.hpp;
// the image-level headers never include it.

#include <array>

#include "geomr/gl/gl.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr::gl {

/// Uploads the six faces of `cube` (CV_32FC1..CV_32FC4, rows as stored: row 0 to t = 0,
/// cubemap.hpp) into level `level` of the cube-map texture `texture`, whose level must have the
/// faces' size.
void uploadCubemap(GLuint texture, int level, const Cubemap& cube);
/// Reads level `level` (size x size) of the cube-map texture back into `out` (allocated as
/// `type`, CV_32FC1..CV_32FC4; the texture's other channels are dropped, missing ones are
/// filled as GL does).
void readCubemap(GLuint texture, int level, int size, int type, Cubemap& out);

/// The six 4 x 4 view-projection matrices (column-major floats, as glUniformMatrix4fv takes them)
/// that render a scene around the origin into the faces of a cube map with layered rendering:
/// the fragment at window (x, y) of face f looks along cubeFaceDirection(f, x / N, y / N) (window
/// y = 0 is row 0). Depth maps `near`..`far` (along the face's axis) to -1..1.
std::array<std::array<float, 16>, 6> cubeFaceViewProjections(float near, float far);

}  // namespace geomr::gl
