// Prefiltered environment maps on the GPU for the lighting pass (lighting_gl.hpp).

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/gl/texture_io.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

/// Uploads a square CV_32FC3 face, resampled (area) to `size` when it has another size.
void uploadFace(GLuint cube, int level, int face, const cv::Mat& image, int size) {
  constexpr const char* who = "EnvironmentTextures::upload";
  requireImage(image, CV_32FC3, who, "a cube face");
  if (image.rows != image.cols)
    throw PreconditionError(std::string(who) + ": cube faces are square");
  cv::Mat m = image;
  if (image.rows != size) cv::resize(image, m, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  gl::uploadCubeFace(cube, level, face, m);
}

}  // namespace

EnvironmentTextures::EnvironmentTextures() {
  const cv::Mat black(1, 1, CV_32FC3, cv::Scalar::all(0));
  mBlackCube = gl::makeTextureCube(GL_RGB16F, 1, 1, true);
  for (int f = 0; f < 6; ++f) gl::uploadCubeFace(mBlackCube.id(), 0, f, black);
  mBlack2D = gl::makeTexture2D(GL_RGB16F, 1, 1, 1, true);
  gl::uploadImage(mBlack2D.id(), black);
}

void EnvironmentTextures::upload(const EnvironmentMaps& maps) {
  constexpr const char* who = "EnvironmentTextures::upload";
  if (maps.specular.empty()) throw PreconditionError(std::string(who) + ": no specular mips");
  requireImage(maps.dfg, CV_32FC3, who, "the DFG table");
  requireImage(maps.specular[0][0], CV_32FC3, who, "specular face 0");
  requireImage(maps.irradiance[0], CV_32FC3, who, "irradiance face 0");
  const int n0 = maps.specular[0][0].rows;
  mSpecularLevels = std::min(static_cast<int>(maps.specular.size()), gl::fullMipLevels(n0, n0));
  mSpecular = gl::makeTextureCube(GL_RGB16F, n0, mSpecularLevels, true);
  for (int level = 0; level < mSpecularLevels; ++level) {
    for (int f = 0; f < 6; ++f) {
      uploadFace(mSpecular.id(), level, f, maps.specular[level][f], std::max(1, n0 >> level));
    }
  }
  const int ni = maps.irradiance[0].rows;
  mIrradiance = gl::makeTextureCube(GL_RGB16F, ni, 1, true);
  for (int f = 0; f < 6; ++f) uploadFace(mIrradiance.id(), 0, f, maps.irradiance[f], ni);
  mDfg = gl::makeTexture2D(GL_RGB32F, maps.dfg.cols, maps.dfg.rows, 1, true);
  gl::uploadImage(mDfg.id(), maps.dfg);
  mHasMaps = true;
}

void EnvironmentTextures::bind(const gl::Program& p, GLuint specularUnit, GLuint irradianceUnit,
                               GLuint dfgUnit, bool use) const {
  const bool maps = use && mHasMaps;
  glBindTextureUnit(specularUnit, maps ? mSpecular.id() : mBlackCube.id());
  glBindTextureUnit(irradianceUnit, maps ? mIrradiance.id() : mBlackCube.id());
  glBindTextureUnit(dfgUnit, maps ? mDfg.id() : mBlack2D.id());
  p.set("uEnvSpecular", static_cast<int>(specularUnit));
  p.set("uEnvIrradiance", static_cast<int>(irradianceUnit));
  p.set("uDfg", static_cast<int>(dfgUnit));
  p.set("uHasDfg", maps ? 1 : 0);
  p.set("uEnvSpecularLods", static_cast<float>(maps ? mSpecularLevels - 1 : 0));
}

}  // namespace geomr
