#include "geomr/lighting/gl_cubemap.hpp"

#include <string>

#include "geomr/core/error.hpp"

namespace geomr::gl {

namespace {

GLenum formatOf(int channels) {
  switch (channels) {
    case 1:
      return GL_RED;
    case 2:
      return GL_RG;
    case 3:
      return GL_RGB;
    default:
      return GL_RGBA;
  }
}

}  // namespace

void uploadCubemap(GLuint texture, int level, const Cubemap& cube) {
  cube.validate("uploadCubemap");
  const int n = cube.size();
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  for (int f = 0; f < 6; ++f) {
    const cv::Mat face = cube.faces[f].isContinuous() ? cube.faces[f] : cube.faces[f].clone();
    glTextureSubImage3D(texture, level, 0, 0, f, n, n, 1, formatOf(face.channels()), GL_FLOAT,
                        face.data);
  }
}

void readCubemap(GLuint texture, int level, int size, int type, Cubemap& out) {
  if (CV_MAT_DEPTH(type) != CV_32F) throw PreconditionError("readCubemap: expected a CV_32F type");
  if (out.empty() || out.size() != size || out.type() != type) out = Cubemap::create(size, type);
  const int channels = CV_MAT_CN(type);
  const GLsizei bytes = static_cast<GLsizei>(size) * size * channels * sizeof(float);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  for (int f = 0; f < 6; ++f) {
    glGetTextureSubImage(texture, level, 0, 0, f, size, size, 1, formatOf(channels), GL_FLOAT,
                         bytes, out.faces[f].data);
  }
}

std::array<std::array<float, 16>, 6> cubeFaceViewProjections(float near, float far) {
  // Rows of (sc, tc, ma) as linear forms of the direction, per face (cubeFaceCoords).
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
