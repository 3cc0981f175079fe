#include "geomr/lighting/cubemap.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geomr/core/colour.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/core/image_io.hpp"

namespace geomr {

namespace {

constexpr double kPi = 3.14159265358979323846;

/// Texel (x, y) of `face`, `channels` floats.
inline const float* texel(const Cubemap& cube, int face, int x, int y) {
  return cube.faces[face].ptr<float>(y) +
         static_cast<std::ptrdiff_t>(x) * cube.faces[face].channels();
}

/// Area of the spherical projection of the face rectangle [0, x] x [0, y] (cube face at
/// distance 1, coordinates in [-1, 1]): the usual closed form for texel solid angles.
inline double areaElement(double x, double y) {
  return std::atan2(x * y, std::sqrt(x * x + y * y + 1.0));
}

}  // namespace

Cubemap Cubemap::create(int size, int type, const cv::Scalar& value) {
  if (size <= 0) throw PreconditionError("Cubemap::create: size " + std::to_string(size) + " <= 0");
  Cubemap c;
  for (auto& f : c.faces) f = cv::Mat(size, size, type, value);
  return c;
}

Cubemap Cubemap::clone() const {
  Cubemap c;
  for (int i = 0; i < 6; ++i) c.faces[i] = faces[i].clone();
  return c;
}

void Cubemap::validate(const char* what) const {
  const int n = faces[0].cols;
  for (int i = 0; i < 6; ++i) {
    const cv::Mat& f = faces[i];
    if (f.empty() || f.rows != n || f.cols != n || f.type() != faces[0].type() ||
        f.depth() != CV_32F) {
      throw PreconditionError(std::string(what) + ": cube face " + std::to_string(i) +
                              " is not a non-empty square CV_32F image like face 0");
    }
  }
}

Eigen::Vector3f cubeFaceDirection(int face, float s, float t) {
  const float sc = 2.0f * s - 1.0f, tc = 2.0f * t - 1.0f;
  switch (face) {
    case kPosX:
      return {1.0f, -tc, -sc};
    case kNegX:
      return {-1.0f, -tc, sc};
    case kPosY:
      return {sc, 1.0f, tc};
    case kNegY:
      return {sc, -1.0f, -tc};
    case kPosZ:
      return {sc, -tc, 1.0f};
    default:
      return {-sc, -tc, -1.0f};
  }
}

Eigen::Vector3f cubeTexelDirection(int face, int x, int y, int size) {
  return cubeFaceDirection(face, (x + 0.5f) / size, (y + 0.5f) / size).normalized();
}

void cubeFaceCoords(const Eigen::Vector3f& d, int& face, float& s, float& t) {
  // A NaN or infinite direction would become a NaN texel coordinate, and its int cast an
  // out-of-bounds read in every caller.
  if (!d.allFinite() || d.isZero(0.0f)) {
    throw PreconditionError("cubeFaceCoords: direction must be finite and non-zero");
  }
  const float ax = std::abs(d[0]), ay = std::abs(d[1]), az = std::abs(d[2]);
  float sc, tc, ma;
  if (ax >= ay && ax >= az) {
    ma = ax;
    face = d[0] > 0 ? kPosX : kNegX;
    sc = d[0] > 0 ? -d[2] : d[2];
    tc = -d[1];
  } else if (ay >= az) {
    ma = ay;
    face = d[1] > 0 ? kPosY : kNegY;
    sc = d[0];
    tc = d[1] > 0 ? d[2] : -d[2];
  } else {
    ma = az;
    face = d[2] > 0 ? kPosZ : kNegZ;
    sc = d[2] > 0 ? d[0] : -d[0];
    tc = -d[1];
  }
  s = 0.5f * (sc / ma + 1.0f);
  t = 0.5f * (tc / ma + 1.0f);
}

double cubeTexelSolidAngle(int x, int y, int size) {
  const double x0 = 2.0 * x / size - 1.0, x1 = 2.0 * (x + 1) / size - 1.0;
  const double y0 = 2.0 * y / size - 1.0, y1 = 2.0 * (y + 1) / size - 1.0;
  return areaElement(x0, y0) - areaElement(x0, y1) - areaElement(x1, y0) + areaElement(x1, y1);
}

void cubeNearestTexel(const Eigen::Vector3f& d, int size, int& face, int& x, int& y) {
  float s, t;
  cubeFaceCoords(d, face, s, t);
  x = std::clamp(static_cast<int>(s * size), 0, size - 1);
  y = std::clamp(static_cast<int>(t * size), 0, size - 1);
}

namespace {

/// Bilinear on one face with texel coordinates clamped into it (used for neighbours across an
/// edge, whose extrapolated centres land inside the adjacent face).
template <int C>
void sampleFaceClamped(const Cubemap& cube, int face, float fx, float fy, float* out) {
  constexpr int channels = C;
  const int n = cube.size();
  fx = std::clamp(fx, 0.0f, n - 1.0f);
  fy = std::clamp(fy, 0.0f, n - 1.0f);
  const int x0 = std::min(static_cast<int>(fx), std::max(n - 2, 0));
  const int y0 = std::min(static_cast<int>(fy), std::max(n - 2, 0));
  const int x1 = std::min(x0 + 1, n - 1), y1 = std::min(y0 + 1, n - 1);
  const float wx = fx - x0, wy = fy - y0;
  const float* p00 = texel(cube, face, x0, y0);
  const float* p10 = texel(cube, face, x1, y0);
  const float* p01 = texel(cube, face, x0, y1);
  const float* p11 = texel(cube, face, x1, y1);
  for (int c = 0; c < channels; ++c) {
    out[c] = (1 - wy) * ((1 - wx) * p00[c] + wx * p10[c]) + wy * ((1 - wx) * p01[c] + wx * p11[c]);
  }
}

/// Channel count as a template parameter: the loops unroll (the prefilter's inner loop).
template <int C>
void sampleCubemapT(const Cubemap& cube, const Eigen::Vector3f& d, float* out) {
  const int n = cube.size();
  constexpr int channels = C;
  int face;
  float s, t;
  cubeFaceCoords(d, face, s, t);
  const float fx = s * n - 0.5f, fy = t * n - 0.5f;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const float wx = fx - x0, wy = fy - y0;
  if (x0 >= 0 && y0 >= 0 && x0 + 1 < n && y0 + 1 < n) {
    sampleFaceClamped<C>(cube, face, fx, fy, out);
    return;
  }
  // A neighbour outside the face: follow its extrapolated texel centre onto the face it points
  // into and interpolate there, so values continue smoothly across edges and corners.
  const float w[4] = {(1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy};
  float v[4][4];
  for (int k = 0; k < 4; ++k) {
    const int xi = x0 + (k & 1), yi = y0 + (k >> 1);
    if (xi >= 0 && yi >= 0 && xi < n && yi < n) {
      const float* p = texel(cube, face, xi, yi);
      for (int c = 0; c < channels; ++c) v[k][c] = p[c];
    } else {
      int f2;
      float s2, t2;
      cubeFaceCoords(cubeFaceDirection(face, (xi + 0.5f) / n, (yi + 0.5f) / n), f2, s2, t2);
      sampleFaceClamped<C>(cube, f2, s2 * n - 0.5f, t2 * n - 0.5f, v[k]);
    }
  }
  for (int c = 0; c < channels; ++c) {
    out[c] = w[0] * v[0][c] + w[1] * v[1][c] + w[2] * v[2][c] + w[3] * v[3][c];
  }
}

}  // namespace

void sampleCubemap(const Cubemap& cube, const Eigen::Vector3f& d, float* out) {
  switch (cube.faces[0].channels()) {
    case 1:
      return sampleCubemapT<1>(cube, d, out);
    case 2:
      return sampleCubemapT<2>(cube, d, out);
    case 3:
      return sampleCubemapT<3>(cube, d, out);
    default:
      return sampleCubemapT<4>(cube, d, out);
  }
}

cv::Vec3f sampleCubemap(const Cubemap& cube, const Eigen::Vector3f& d) {
  cv::Vec3f v;
  sampleCubemapT<3>(cube, d, v.val);
  return v;
}

Eigen::Vector3f equirectDirection(double u, double v, int width, int height) {
  const double phi = 2.0 * kPi * (u + 0.5) / width - kPi;
  const double theta = kPi / 2.0 - kPi * (v + 0.5) / height;
  const double c = std::cos(theta);
  return {static_cast<float>(c * std::sin(phi)), static_cast<float>(-std::sin(theta)),
          static_cast<float>(c * std::cos(phi))};
}

void equirectCoords(const Eigen::Vector3f& d, int width, int height, double& u, double& v) {
  const Eigen::Vector3d e = d.cast<double>();
  const double theta = std::asin(std::clamp(-e.y() / e.norm(), -1.0, 1.0));
  const double phi = std::atan2(e.x(), e.z());
  u = (phi + kPi) * width / (2.0 * kPi) - 0.5;
  v = (kPi / 2.0 - theta) * height / kPi - 0.5;
}

cv::Vec3f sampleEquirect(const cv::Mat& pano, double u, double v) {
  if (!std::isfinite(u) || !std::isfinite(v)) {
    throw PreconditionError("sampleEquirect: pixel coordinates must be finite");
  }
  const int w = pano.cols, h = pano.rows;
  // Far outside the panorama the pole reflection below does not bring a row back in: wrap u and
  // clamp v first (both exact for the one or two rows beyond an edge that bilinear taps reach).
  u = std::fmod(u, double(w));
  v = std::clamp(v, -1.0, double(h));
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const float wx = static_cast<float>(u - x0), wy = static_cast<float>(v - y0);
  auto at = [&](int x, int y) -> const cv::Vec3f& {
    if (y < 0) {
      y = -1 - y;
      x += w / 2;
    } else if (y >= h) {
      y = 2 * h - 1 - y;
      x += w / 2;
    }
    x %= w;
    if (x < 0) x += w;
    return pano.at<cv::Vec3f>(y, x);
  };
  return (1 - wx) * (1 - wy) * at(x0, y0) + wx * (1 - wy) * at(x0 + 1, y0) +
         (1 - wx) * wy * at(x0, y0 + 1) + wx * wy * at(x0 + 1, y0 + 1);
}

Cubemap equirectToCubemap(const cv::Mat& pano, int size, int supersample) {
  requireImage(pano, CV_32FC3, "equirectToCubemap", "the panorama");
  if (pano.cols != 2 * pano.rows) {
    throw PreconditionError("equirectToCubemap: the panorama is " + describeImage(pano) +
                            ", not 2H x H");
  }
  if (supersample < 1) throw PreconditionError("equirectToCubemap: supersample < 1");
  Cubemap cube = Cubemap::create(size);
  const float inv = 1.0f / (supersample * supersample);
  cv::parallel_for_(cv::Range(0, 6 * size), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / size, y = row % size;
      cv::Vec3f* out = cube.faces[f].ptr<cv::Vec3f>(y);
      for (int x = 0; x < size; ++x) {
        cv::Vec3f sum(0, 0, 0);
        for (int j = 0; j < supersample; ++j) {
          for (int i = 0; i < supersample; ++i) {
            const float s = (x + (i + 0.5f) / supersample) / size;
            const float t = (y + (j + 0.5f) / supersample) / size;
            double u, v;
            equirectCoords(cubeFaceDirection(f, s, t), pano.cols, pano.rows, u, v);
            sum += sampleEquirect(pano, u, v);
          }
        }
        out[x] = sum * inv;
      }
    }
  });
  return cube;
}

cv::Mat cubemapToEquirect(const Cubemap& cube, int width) {
  cube.validate("cubemapToEquirect");
  if (width < 2 || width % 2) throw PreconditionError("cubemapToEquirect: width must be even");
  const int height = width / 2, channels = cube.faces[0].channels();
  cv::Mat pano(height, width, CV_32FC(channels));
  cv::parallel_for_(cv::Range(0, height), [&](const cv::Range& r) {
    for (int v = r.start; v < r.end; ++v) {
      float* out = pano.ptr<float>(v);
      for (int u = 0; u < width; ++u) {
        sampleCubemap(cube, equirectDirection(u, v, width, height), out + u * channels);
      }
    }
  });
  return pano;
}

Cubemap rotateCubemap(const Cubemap& cube, const Eigen::Matrix3f& sourceFromResult) {
  cube.validate("rotateCubemap");
  const int n = cube.size();
  Cubemap out = Cubemap::create(n, cube.type());
  cv::parallel_for_(cv::Range(0, 6 * n), [&](const cv::Range& r) {
    for (int row = r.start; row < r.end; ++row) {
      const int f = row / n, y = row % n;
      float* dst = out.faces[f].ptr<float>(y);
      for (int x = 0; x < n; ++x) {
        const Eigen::Vector3f d = cubeFaceDirection(f, (x + 0.5f) / n, (y + 0.5f) / n);
        sampleCubemap(cube, sourceFromResult * d, dst + x * cube.faces[0].channels());
      }
    }
  });
  return out;
}

namespace {

/// Refuses non-finite values of the CV_32FC3 `rgb` read from `path` and clamps negative ones to
/// 0, returning their count.
std::size_t checkPanoramaValues(cv::Mat& rgb, const std::string& path) {
  std::size_t nonFinite = 0, negative = 0;
  cv::Point first(-1, -1);
  for (int y = 0; y < rgb.rows; ++y) {
    float* row = rgb.ptr<float>(y);
    for (int i = 0; i < rgb.cols * 3; ++i) {
      if (!std::isfinite(row[i])) {
        if (nonFinite++ == 0) first = cv::Point(i / 3, y);
      } else if (row[i] < 0.0f) {
        row[i] = 0.0f;
        ++negative;
      }
    }
  }
  if (nonFinite > 0) {
    throw InputError("panorama '" + path + "' has " + std::to_string(nonFinite) +
                     " NaN or infinite values (the first at pixel x = " + std::to_string(first.x) +
                     ", y = " + std::to_string(first.y) + "); expected finite radiance");
  }
  return negative;
}

}  // namespace

cv::Mat readPanorama(const std::string& path, PanoramaReadStats* stats) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError("panorama '" + path + "' does not exist or is not a file");
  }
  // Debian's OpenCV decodes EXR only when this is set before the first read.
  ::setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  cv::Mat bgr;
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension == ".jpg" || extension == ".jpeg") {
    // GeoMR's JPEG reader refuses corrupt data that libjpeg would decode into a partly grey image.
    cv::cvtColor(readColorImage(path), bgr, cv::COLOR_RGB2BGR);
  } else {
    try {
      bgr = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
    } catch (const cv::Exception& e) {
      throw InputError("panorama '" + path + "' cannot be decoded: " + e.what());
    }
  }
  if (bgr.empty()) throw InputError("panorama '" + path + "' cannot be decoded");
  if (bgr.cols != 2 * bgr.rows) {
    throw InputError("panorama '" + path + "' is " + std::to_string(bgr.cols) + " x " +
                     std::to_string(bgr.rows) + "; expected an equirectangular 2H x H image");
  }
  cv::Mat rgb;
  if (bgr.depth() == CV_8U || bgr.depth() == CV_16U) {
    // 8- and 16-bit pictures are sRGB-encoded display images: decode to linear (IEC 61966-2-1).
    bgr.convertTo(rgb, CV_32F, bgr.depth() == CV_8U ? 1.0 / 255.0 : 1.0 / 65535.0);
    cv::Mat channels = rgb.reshape(1);
    channels.forEach<float>([](float& c, const int*) { c = srgbToLinear(c); });
  } else {
    bgr.convertTo(rgb, CV_32F);
    const std::size_t clamped = checkPanoramaValues(rgb, path);
    if (stats) stats->negativeClamped = clamped;
  }
  cv::cvtColor(rgb, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace geomr
