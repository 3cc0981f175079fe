// The LTC table on the GPU (ltc_textures.hpp).

#include "ltc_textures.hpp"

#include <opencv2/core/mat.hpp>

#include "geomr/lighting/ltc.hpp"

namespace geomr {

LtcTextures::LtcTextures() {
  constexpr int n = ltc::kTableSize;
  cv::Mat matrix(n, n, CV_32FC4), amplitude(n, n, CV_32FC4);
  for (int row = 0; row < n; ++row) {
    for (int column = 0; column < n; ++column) {
      const ltc::GgxLobe lobe = ltc::tableNode(row, column);
      const Eigen::Matrix3f& m = lobe.inverseMatrix;
      matrix.at<cv::Vec4f>(row, column) = {m(0, 0), m(0, 2), m(2, 0), m(2, 2)};
      amplitude.at<cv::Vec4f>(row, column) = {lobe.norm, lobe.fresnel, 0.0f, 0.0f};
    }
  }
  mTable = gl::makeTexture2DArray(GL_RGBA32F, n, n, 2, true);
  glTextureSubImage3D(mTable.id(), 0, 0, 0, 0, n, n, 1, GL_RGBA, GL_FLOAT, matrix.data);
  glTextureSubImage3D(mTable.id(), 0, 0, 0, 1, n, n, 1, GL_RGBA, GL_FLOAT, amplitude.data);
}

void LtcTextures::bind(const gl::Program& p, GLuint unit) const {
  glBindTextureUnit(unit, mTable.id());
  p.set("uLtc", static_cast<int>(unit));
}

}  // namespace geomr
