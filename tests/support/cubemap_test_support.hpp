#pragma once
// Helpers of the cube-map tests (lighting, environment).

#include <opencv2/core.hpp>

#include "geomr/lighting/cubemap.hpp"

namespace geomr::test {

/// A CV_32FC3 cube map of face size n holding the cv::Vec3f f(d) at every texel centre, d the
/// world-frame unit Eigen::Vector3f of the texel (cubeTexelDirection).
template <typename F>
Cubemap cubeOf(int n, F f) {
  Cubemap c = Cubemap::create(n);
  for (int face = 0; face < 6; ++face)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        c.faces[face].at<cv::Vec3f>(y, x) = f(cubeTexelDirection(face, x, y, n));
  return c;
}

}  // namespace geomr::test
