#pragma once
// cv::Mat images to and from GL textures: 2D images and the six faces of cube maps. Rows go as
// stored (row 0 first, no vertical flip: gbuffer/gl_camera.hpp), face f is cube-map layer f
// (OpenGL order +X, -X, +Y, -Y, +Z, -Z, the layout of lighting/cubemap.hpp). Images may have any
// row stride. GL-level: includes gl.hpp.

#include <array>

#include <opencv2/core/mat.hpp>

#include "geomr/gl/gl.hpp"

namespace geomr::gl {

/// Uploads `image` (CV_8U, CV_16U or CV_32F, 1 to 4 channels) into level `level` of the 2D
/// texture `texture`, whose level must have the image's size. 8- and 16-bit data are normalised;
/// for an integer internal format (GL_R8UI, ...) use uploadIntegerImage. Throws
/// PreconditionError for other image types.
void uploadImage(GLuint texture, const cv::Mat& image, int level = 0);
/// As uploadImage, into level 0 of a texture with an integer internal format (GL_R8UI, ...).
void uploadIntegerImage(GLuint texture, const cv::Mat& image);
/// Level `level` (of `size`) of the 2D texture `texture`, read back as an image of `type`
/// (CV_8U, CV_16U or CV_32F, 1 to 4 channels; GL converts from the internal format). Blocks.
cv::Mat readImage(GLuint texture, cv::Size size, int type, int level = 0);

/// Uploads `image` into face `face` (0..5) of level `level` of the cube map `cube`; the level
/// must have the image's size. Types as uploadImage.
void uploadCubeFace(GLuint cube, int level, int face, const cv::Mat& image);
/// Uploads six faces (non-empty, square, of one size and type) into level `level` of `cube`.
/// Throws PreconditionError naming the face that is not.
void uploadCubeFaces(GLuint cube, int level, const std::array<cv::Mat, 6>& faces);
/// Reads level `level` (`size` x `size` texels) of the cube map `cube` back into `faces`,
/// (re)allocated as `type` (CV_8U, CV_16U or CV_32F, 1 to 4 channels; GL drops the texture's
/// other channels and fills missing ones). Blocks.
void readCubeFaces(GLuint cube, int level, int size, int type, std::array<cv::Mat, 6>& faces);

}  // namespace geomr::gl
