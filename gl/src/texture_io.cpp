// cv::Mat <-> GL texture transfers (texture_io.hpp).

#include "geomr/gl/texture_io.hpp"

#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr::gl {

namespace {

/// Client-side pixel format and type of a cv::Mat type, as glTextureSubImage / glGetTextureImage
/// take them.
struct PixelTransfer {
  GLenum format;
  GLenum type;
};

PixelTransfer transferOf(int cvType, bool integer, const char* who) {
  const int channels = CV_MAT_CN(cvType);
  GLenum type = 0;
  switch (CV_MAT_DEPTH(cvType)) {
    case CV_8U:
      type = GL_UNSIGNED_BYTE;
      break;
    case CV_16U:
      type = GL_UNSIGNED_SHORT;
      break;
    case CV_32F:
      type = GL_FLOAT;
      break;
    default:
      break;
  }
  if (type == 0 || channels < 1 || channels > 4) {
    throw PreconditionError(std::string(who) + ": images of CV_8U, CV_16U or CV_32F with 1 to 4 " +
                            "channels expected, got " + cv::typeToString(cvType));
  }
  const GLenum normalised[4] = {GL_RED, GL_RG, GL_RGB, GL_RGBA};
  const GLenum integers[4] = {GL_RED_INTEGER, GL_RG_INTEGER, GL_RGB_INTEGER, GL_RGBA_INTEGER};
  return {(integer ? integers : normalised)[channels - 1], type};
}

cv::Mat continuous(const cv::Mat& image) { return image.isContinuous() ? image : image.clone(); }

GLsizei byteCount(const cv::Mat& image) {
  return static_cast<GLsizei>(image.total() * image.elemSize());
}

void upload2D(GLuint texture, const cv::Mat& image, int level, bool integer) {
  if (image.empty()) throw PreconditionError("gl::uploadImage: empty image");
  const PixelTransfer p = transferOf(image.type(), integer, "gl::uploadImage");
  const cv::Mat c = continuous(image);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage2D(texture, level, 0, 0, c.cols, c.rows, p.format, p.type, c.data);
}

}  // namespace

void uploadImage(GLuint texture, const cv::Mat& image, int level) {
  upload2D(texture, image, level, false);
}

void uploadIntegerImage(GLuint texture, const cv::Mat& image) { upload2D(texture, image, 0, true); }

cv::Mat readImage(GLuint texture, cv::Size size, int type, int level) {
  const PixelTransfer p = transferOf(type, false, "gl::readImage");
  cv::Mat m(size, type);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glGetTextureImage(texture, level, p.format, p.type, byteCount(m), m.data);
  return m;
}

void uploadCubeFace(GLuint cube, int level, int face, const cv::Mat& image) {
  if (face < 0 || face > 5) throw PreconditionError("gl::uploadCubeFace: face must be 0..5");
  if (image.empty() || image.rows != image.cols) {
    throw PreconditionError("gl::uploadCubeFace: a square face expected, got " +
                            describeImage(image));
  }
  const PixelTransfer p = transferOf(image.type(), false, "gl::uploadCubeFace");
  const cv::Mat c = continuous(image);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage3D(cube, level, 0, 0, face, c.cols, c.rows, 1, p.format, p.type, c.data);
}

void uploadCubeFaces(GLuint cube, int level, const std::array<cv::Mat, 6>& faces) {
  if (faces[0].empty() || faces[0].rows != faces[0].cols) {
    throw PreconditionError("gl::uploadCubeFaces: face 0 must be square, got " +
                            describeImage(faces[0]));
  }
  for (int f = 1; f < 6; ++f) {
    requireImage(faces[f], faces[0].type(), faces[0].size(), "gl::uploadCubeFaces",
                 "face " + std::to_string(f) + " (like face 0)");
  }
  for (int f = 0; f < 6; ++f) uploadCubeFace(cube, level, f, faces[f]);
}

void readCubeFaces(GLuint cube, int level, int size, int type, std::array<cv::Mat, 6>& faces) {
  if (size < 1) throw PreconditionError("gl::readCubeFaces: size must be >= 1");
  const PixelTransfer p = transferOf(type, false, "gl::readCubeFaces");
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  for (int f = 0; f < 6; ++f) {
    if (!faces[f].isContinuous()) faces[f].release();  // a view into a larger image
    faces[f].create(size, size, type);
    glGetTextureSubImage(cube, level, 0, 0, f, size, size, 1, p.format, p.type, byteCount(faces[f]),
                         faces[f].data);
  }
}

}  // namespace geomr::gl
