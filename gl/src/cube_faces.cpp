// Per-face view-projections of layered cube-map rendering (cube_faces.hpp).

#include "geomr/gl/cube_faces.hpp"

namespace geomr::gl {

std::array<std::array<float, 16>, 6> cubeFaceViewProjections(float near, float far) {
  // Rows of (sc, tc, ma) as linear forms of the direction, per face (table 8.19).
  const float rows[6][3][3] = {
      {{0, 0, -1}, {0, -1, 0}, {1, 0, 0}},   // +X: sc = -z, tc = -y, ma = x
      {{0, 0, 1}, {0, -1, 0}, {-1, 0, 0}},   // -X
      {{1, 0, 0}, {0, 0, 1}, {0, 1, 0}},     // +Y
      {{1, 0, 0}, {0, 0, -1}, {0, -1, 0}},   // -Y
      {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}},    // +Z
      {{-1, 0, 0}, {0, -1, 0}, {0, 0, -1}},  // -Z
  };
  const float a = (far + near) / (far - near), b = -2.0f * far * near / (far - near);
  std::array<std::array<float, 16>, 6> m{};
  for (int f = 0; f < 6; ++f) {
    auto at = [&](int r, int c) -> float& { return m[f][c * 4 + r]; };
    for (int c = 0; c < 3; ++c) {
      at(0, c) = rows[f][0][c];
      at(1, c) = rows[f][1][c];
      at(2, c) = a * rows[f][2][c];
      at(3, c) = rows[f][2][c];
    }
    at(2, 3) = b;
  }
  return m;
}

}  // namespace geomr::gl
