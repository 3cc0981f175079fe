#pragma once
// Rendering into the six faces of a cube map in one layered draw (shaders/cube_layers.geom,
// shaders/cube_face.glsl): the per-face view-projections of a scene around the cube's centre.
// Face order and orientation are OpenGL's (4.6 core specification, table 8.19), the layout of
// lighting/cubemap.hpp. No GL declarations needed.

#include <array>

namespace geomr::gl {

/// The six 4 x 4 view-projection matrices (column-major floats, as glUniformMatrix4fv takes them)
/// that render a scene around the origin into the faces of a cube map with layered rendering:
/// the fragment at window (x, y) of face f looks along cubeFaceDirection(f, x / N, y / N)
/// (cube_face.glsl; window y = 0 is row 0). Depth maps `near`..`far` (along the face's axis) to
/// -1..1.
std::array<std::array<float, 16>, 6> cubeFaceViewProjections(float near, float far);

}  // namespace geomr::gl
