#include "geomr/environment/single_image.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {

/// Continuous texel coordinates (centres at integers) of direction d on the plane of `face`.
cv::Point2f faceTexel(int face, const cv::Vec3d& d, int n) {
  double sc = 0, tc = 0;
  switch (face) {
    case kPosX:
      sc = -d[2] / d[0];
      tc = -d[1] / d[0];
      break;
    case kNegX:
      sc = d[2] / -d[0];
      tc = -d[1] / -d[0];
      break;
    case kPosY:
      sc = d[0] / d[1];
      tc = d[2] / d[1];
      break;
    case kNegY:
      sc = d[0] / -d[1];
      tc = -d[2] / -d[1];
      break;
    case kPosZ:
      sc = d[0] / d[2];
      tc = -d[1] / d[2];
      break;
    default:
      sc = -d[0] / -d[2];
      tc = -d[1] / -d[2];
      break;
  }
  return {static_cast<float>(0.5 * (sc + 1.0) * n - 0.5),
          static_cast<float>(0.5 * (tc + 1.0) * n - 0.5)};
}

}  // namespace

void SingleImageOptions::validate() const {
  if (faceSize <= 0 || faceSize % 2) {
    throw PreconditionError("SingleImageOptions: faceSize " + std::to_string(faceSize) +
                            " must be even and > 0");
  }
  if (centreFraction != 0.0 && !(centreFraction > 0.5 && centreFraction < 1.0)) {
    throw PreconditionError("SingleImageOptions: centreFraction " + std::to_string(centreFraction) +
                            " must be 0 (automatic) or in (0.5, 1)");
  }
}

double SingleImageOptions::resolveCentreFraction(cv::Size image) const {
  if (centreFraction != 0.0) return centreFraction;
  const double mi = std::min(image.width, image.height);
  const double f = 1.0 - (mi - faceSize) / 2.0 / mi;  // thesis formula, O_h = O_w = faceSize
  return std::clamp(f, kMinCentreFraction, kMaxCentreFraction);
}

std::vector<SingleImageRegion> singleImageRegions(cv::Size image, const SingleImageOptions& o) {
  o.validate();
  if (image.width < 2 || image.height < 2)
    throw PreconditionError("singleImageRegions: image too small");
  const int n = o.faceSize, h = n / 2;
  const double f = o.resolveCentreFraction(image), g = 1.0 - f;
  struct Spec {
    int face;
    cv::Rect front, back;  // texels of the front (z > 0) and back (z < 0) part
    cv::Vec3d dir[4];      // corner directions of the front part
    cv::Point2d img[4];    // their normalised image coordinates
  };
  // Corner correspondences, camera frame (x right, y down, z forward): derivation in the header.
  const Spec specs[5] = {
      {kPosZ,
       {0, 0, n, n},
       {0, 0, n, n},
       {{-1, -1, 1}, {1, -1, 1}, {1, 1, 1}, {-1, 1, 1}},
       {{g, g}, {f, g}, {f, f}, {g, f}}},
      {kPosX,
       {0, 0, h, n},
       {h, 0, h, n},
       {{1, -1, 1}, {1, -1, 0}, {1, 1, 0}, {1, 1, 1}},
       {{f, g}, {1, 0}, {1, 1}, {f, f}}},
      {kNegX,
       {h, 0, h, n},
       {0, 0, h, n},
       {{-1, -1, 1}, {-1, -1, 0}, {-1, 1, 0}, {-1, 1, 1}},
       {{g, g}, {0, 0}, {0, 1}, {g, f}}},
      {kNegY,
       {0, 0, n, h},
       {0, h, n, h},
       {{-1, -1, 1}, {1, -1, 1}, {1, -1, 0}, {-1, -1, 0}},
       {{g, g}, {f, g}, {1, 0}, {0, 0}}},
      {kPosY,
       {0, h, n, h},
       {0, 0, n, h},
       {{-1, 1, 1}, {1, 1, 1}, {1, 1, 0}, {-1, 1, 0}},
       {{g, f}, {f, f}, {1, 1}, {0, 1}}},
  };
  std::vector<SingleImageRegion> regions;
  for (bool back : {false, true}) {
    for (const Spec& s : specs) {
      const int face = back && s.face == kPosZ ? kNegZ : s.face;
      cv::Point2f src[4], dst[4];
      for (int k = 0; k < 4; ++k) {
        // The back is the mirror image in z: the flipped copy seen from behind.
        const cv::Vec3d d(s.dir[k][0], s.dir[k][1], back ? -s.dir[k][2] : s.dir[k][2]);
        src[k] = faceTexel(face, d, n);
        dst[k] = cv::Point2f(static_cast<float>(s.img[k].x * image.width - 0.5),
                             static_cast<float>(s.img[k].y * image.height - 0.5));
      }
      regions.push_back({face, back ? s.back : s.front,
                         cv::Matx33d(cv::getPerspectiveTransform(src, dst)), back});
    }
  }
  return regions;
}

Cubemap estimateSingleImage(const cv::Mat& image, const SingleImageOptions& o) {
  if (image.empty() || (image.type() != CV_32FC3 && image.type() != CV_8UC3)) {
    throw PreconditionError("estimateSingleImage: the image must be CV_32FC3 or CV_8UC3, got " +
                            describeImage(image));
  }
  const std::vector<SingleImageRegion> regions = singleImageRegions(image.size(), o);
  cv::Mat flipped;
  cv::flip(image, flipped, 1);  // the unknown part behind the camera
  const cv::Matx33d flip(-1, 0, image.cols - 1.0, 0, 1, 0, 0, 0, 1);
  Cubemap cube = Cubemap::create(o.faceSize, image.type());
  for (const SingleImageRegion& r : regions) {
    const cv::Matx33d shift(1, 0, r.roi.x, 0, 1, r.roi.y, 0, 0, 1);
    const cv::Matx33d m = (r.back ? flip * r.faceToImage : r.faceToImage) * shift;
    cv::Mat dst = cube.faces[r.face](r.roi);
    cv::warpPerspective(r.back ? flipped : image, dst, cv::Mat(m), r.roi.size(),
                        cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REPLICATE);
  }
  return cube;
}

}  // namespace geomr
