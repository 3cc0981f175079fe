#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {
void uploadFace(GLuint cube, int level, int face, const cv::Mat& image, int size) {
  if (image.type() != CV_32FC3 || image.rows != image.cols || image.empty()) {
    throw PreconditionError("environment maps: cube faces must be square CV_32FC3");
  }
  cv::Mat m = image;
  if (image.rows != size) cv::resize(image, m, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  if (!m.isContinuous()) m = m.clone();
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage3D(cube, level, 0, 0, face, size, size, 1, GL_RGB, GL_FLOAT, m.data);
}
}  // namespace

EnvironmentTextures::EnvironmentTextures() {
  const float black[3] = {0, 0, 0};
  mBlackCube = gl::makeTextureCube(GL_RGB16F, 1, 1, true);
  for (int f = 0; f < 6; ++f) {
    glTextureSubImage3D(mBlackCube.id(), 0, 0, 0, f, 1, 1, 1, GL_RGB, GL_FLOAT, black);
  }
  mBlack2D = gl::makeTexture2D(GL_RGB16F, 1, 1, 1, true);
  glTextureSubImage2D(mBlack2D.id(), 0, 0, 0, 1, 1, GL_RGB, GL_FLOAT, black);
}

void EnvironmentTextures::upload(const EnvironmentMaps& maps) {
  if (maps.specular.empty() || maps.dfg.type() != CV_32FC3) {
    throw PreconditionError("environment maps: specular mips and a CV_32FC3 DFG table needed");
  }
  const int n0 = maps.specular[0][0].rows;
  const int maxLevels = 1 + static_cast<int>(std::floor(std::log2(std::max(n0, 1))));
  mSpecularLevels = std::min(static_cast<int>(maps.specular.size()), maxLevels);
  mSpecular = gl::makeTextureCube(GL_RGB16F, n0, mSpecularLevels, true);
  for (int level = 0; level < mSpecularLevels; ++level) {
    for (int f = 0; f < 6; ++f) {
      uploadFace(mSpecular.id(), level, f, maps.specular[level][f], std::max(1, n0 >> level));
    }
  }
  const int ni = maps.irradiance[0].rows;
  mIrradiance = gl::makeTextureCube(GL_RGB16F, ni, 1, true);
  for (int f = 0; f < 6; ++f) uploadFace(mIrradiance.id(), 0, f, maps.irradiance[f], ni);
  cv::Mat dfg = maps.dfg.isContinuous() ? maps.dfg : maps.dfg.clone();
  mDfg = gl::makeTexture2D(GL_RGB32F, dfg.cols, dfg.rows, 1, true);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTextureSubImage2D(mDfg.id(), 0, 0, 0, dfg.cols, dfg.rows, GL_RGB, GL_FLOAT, dfg.data);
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
