#include "geomr/environment/lookup_texture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bilinear_tap.hpp"
#include "geomr/core/atomic_file.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"

namespace geomr {

namespace {
namespace fs = std::filesystem;

constexpr char kMagic[8] = {'G', 'E', 'O', 'M', 'R', 'L', 'U', 'T'};
constexpr std::uint32_t kVersion = 1;

struct Header {
  char magic[8];
  std::uint32_t version;
  std::int32_t width, height, faceSize;
  double centreFraction;
};

/// Image sizes a table can address: a bilinear tap needs 2 x 2 pixels, and the taps' pixel offsets
/// (3 floats a pixel) are ints.
bool addressable(cv::Size s) {
  // width * height < 2^62 (both < 2^31): no overflow, unlike 3 * width * height.
  return s.width >= 2 && s.height >= 2 &&
         static_cast<long long>(s.width) * s.height <= std::numeric_limits<int>::max() / 3;
}

/// Coordinates a valid file may hold: build() writes texel centres mapped inside the image, in
/// [0, 1] (snapped to 1/32 px); a margin of one image size either side still maps to a border
/// pixel. Anything else (NaN, inf, far outside) is damage.
constexpr float kMinCoordinate = -1.0f, kMaxCoordinate = 2.0f;

/// Throws InputError naming `path` at the first coordinate that is not finite or out of range.
void checkCoordinates(const Cubemap& table, const std::string& path) {
  for (int f = 0; f < 6; ++f) {
    const cv::Mat& face = table.faces[f];
    for (int y = 0; y < face.rows; ++y) {
      const cv::Vec2f* st = face.ptr<cv::Vec2f>(y);
      for (int x = 0; x < face.cols; ++x) {
        const bool ok = st[x][0] >= kMinCoordinate && st[x][0] <= kMaxCoordinate &&
                        st[x][1] >= kMinCoordinate && st[x][1] <= kMaxCoordinate;  // false for NaN
        if (ok) continue;
        std::ostringstream why;
        why << "lookup texture '" << path << "': coordinate (" << st[x][0] << ", " << st[x][1]
            << ") at face " << f << ", texel (" << x << ", " << y << ") (expected finite, in ["
            << kMinCoordinate << ", " << kMaxCoordinate << "])";
        throw InputError(why.str());
      }
    }
  }
}

}  // namespace

LookupTexture LookupTexture::build(cv::Size imageSize, const SingleImageOptions& o) {
  if (!addressable(imageSize)) {
    throw PreconditionError("LookupTexture::build: image size " + std::to_string(imageSize.width) +
                            " x " + std::to_string(imageSize.height) +
                            " (expected at least 2 x 2 and 3 W H < 2^31)");
  }
  LookupTexture lut;
  lut.mImageSize = imageSize;
  lut.mCentreFraction = o.resolveCentreFraction(imageSize);
  SingleImageOptions fixed = o;
  fixed.centreFraction = lut.mCentreFraction;
  lut.mCoordinates = Cubemap::create(o.faceSize, CV_32FC2, cv::Scalar::all(-1));
  // Pixel coordinates as cv::warpPerspective computes them (double, snapped to 1/32 px, the
  // sub-pixel grid of OpenCV's bilinear remap; GL filtering has 1/256), back regions in the
  // flipped copy and then mirrored: so the LUT reproduces estimateSingleImage exactly.
  const cv::Matx33d flip(-1, 0, imageSize.width - 1.0, 0, 1, 0, 0, 0, 1);
  for (const SingleImageRegion& r : singleImageRegions(imageSize, fixed)) {
    const cv::Matx33d m = r.back ? flip * r.faceToImage : r.faceToImage;
    for (int y = r.roi.y; y < r.roi.y + r.roi.height; ++y) {
      cv::Vec2f* row = lut.mCoordinates.faces[r.face].ptr<cv::Vec2f>(y);
      for (int x = r.roi.x; x < r.roi.x + r.roi.width; ++x) {
        const double w = m(2, 0) * x + m(2, 1) * y + m(2, 2);
        const double scale = w != 0.0 ? cv::INTER_TAB_SIZE / w : 0.0;
        double u =
            cvRound((m(0, 0) * x + m(0, 1) * y + m(0, 2)) * scale) / double(cv::INTER_TAB_SIZE);
        const double v =
            cvRound((m(1, 0) * x + m(1, 1) * y + m(1, 2)) * scale) / double(cv::INTER_TAB_SIZE);
        if (r.back) u = imageSize.width - 1.0 - u;
        row[x] = cv::Vec2f(static_cast<float>((u + 0.5) / imageSize.width),
                           static_cast<float>((v + 0.5) / imageSize.height));
      }
    }
  }
  lut.prepareMaps();
  return lut;
}

void LookupTexture::prepareMaps() {
  // One tap per texel: the top-left pixel (float offset into a continuous W x H x 3 image) and the
  // bilinear weights. bilinearTap clamps the coordinates into [0, W - 1] x [0, H - 1] with
  // x0 <= W - 2 (W, H >= 2 here), which reproduces BORDER_REPLICATE for the half pixel outside the
  // centres and keeps every tap of apply() inside the image, whatever the table holds.
  const int w = mImageSize.width, h = mImageSize.height;
  for (int f = 0; f < 6; ++f) {
    const cv::Mat& c = mCoordinates.faces[f];
    mTaps[f].resize(c.total());
    for (int y = 0; y < c.rows; ++y) {
      const cv::Vec2f* st = c.ptr<cv::Vec2f>(y);
      for (int x = 0; x < c.cols; ++x) {
        const BilinearTap t = bilinearTap(st[x][0] * w - 0.5f, st[x][1] * h - 0.5f, w, h);
        mTaps[f][static_cast<std::size_t>(y) * c.cols + x] = {(t.y0 * w + t.x0) * 3, t.wx, t.wy};
      }
    }
  }
}

std::string LookupTexture::cacheFileName(cv::Size imageSize, const SingleImageOptions& o) {
  char name[128];
  std::snprintf(name, sizeof name, "lut-%dx%d-f%.4f-%d.geomrlut", imageSize.width, imageSize.height,
                o.resolveCentreFraction(imageSize), o.faceSize);
  return name;
}

void LookupTexture::save(const std::string& path) const {
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof kMagic);
  h.version = kVersion;
  h.width = mImageSize.width;
  h.height = mImageSize.height;
  h.faceSize = faceSize();
  h.centreFraction = mCentreFraction;
  const std::string partial = partialPath(path);
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    for (const cv::Mat& face : mCoordinates.faces) {
      for (int y = 0; y < face.rows; ++y) {
        out.write(reinterpret_cast<const char*>(face.ptr<float>(y)), face.cols * 2 * sizeof(float));
      }
    }
    out.close();
    if (!out) {
      std::error_code ec;
      fs::remove(partial, ec);
      throw InputError("cannot write lookup texture '" + path + "'");
    }
  }
  commitPartial(partial, path);
}

LookupTexture LookupTexture::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("lookup texture '" + path + "' cannot be opened");
  Header h{};
  in.read(reinterpret_cast<char*>(&h), sizeof h);
  if (!in || std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.version != kVersion) {
    throw InputError("'" + path + "' is not a GeoMR lookup texture (version " +
                     std::to_string(kVersion) + ")");
  }
  if (!addressable(cv::Size(h.width, h.height)) || h.faceSize <= 0 || h.faceSize > 8192 ||
      !(h.centreFraction > 0.5 && h.centreFraction < 1.0)) {
    throw InputError("lookup texture '" + path + "': implausible header");
  }
  // The payload the header announces must be there before it is allocated (up to 3.2 GB).
  const std::uintmax_t expected = sizeof h + 6ull * h.faceSize * h.faceSize * 2 * sizeof(float);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec || size < expected) {
    throw InputError("lookup texture '" + path + "' is truncated (" + std::to_string(size) +
                     " bytes, its header announces " + std::to_string(expected) + ")");
  }
  LookupTexture lut;
  lut.mImageSize = cv::Size(h.width, h.height);
  lut.mCentreFraction = h.centreFraction;
  lut.mCoordinates = Cubemap::create(h.faceSize, CV_32FC2);
  for (cv::Mat& face : lut.mCoordinates.faces) {
    for (int y = 0; y < face.rows; ++y) {
      in.read(reinterpret_cast<char*>(face.ptr<float>(y)), face.cols * 2 * sizeof(float));
    }
  }
  if (!in) throw InputError("lookup texture '" + path + "' is truncated");
  checkCoordinates(lut.mCoordinates, path);
  lut.prepareMaps();
  return lut;
}

LookupTexture LookupTexture::loadOrBuild(cv::Size imageSize, const SingleImageOptions& o,
                                         const std::string& cacheDir, LutCacheStatus* status) {
  LutCacheStatus ignored;
  LutCacheStatus& st = status ? *status : ignored;
  st = {};
  if (cacheDir.empty()) return build(imageSize, o);
  const fs::path file = fs::path(cacheDir) / cacheFileName(imageSize, o);
  st.file = file.string();
  std::error_code ec;
  if (fs::is_regular_file(file, ec)) {
    try {
      LookupTexture lut = load(file.string());
      if (lut.imageSize() == imageSize && lut.faceSize() == o.faceSize &&
          std::abs(lut.centreFraction() - o.resolveCentreFraction(imageSize)) < 1e-9) {
        st.loaded = true;
        return lut;
      }
    } catch (const InputError& e) {
      st.damage = e.what();  // rebuilt and replaced below
    }
  }
  LookupTexture lut = build(imageSize, o);
  fs::create_directories(cacheDir, ec);
  if (ec) throw InputError("cannot create LUT cache folder '" + cacheDir + "': " + ec.message());
  lut.save(file.string());
  return lut;
}

void LookupTexture::apply(const cv::Mat& image, Cubemap& out) const {
  requireImage(image, CV_32FC3, mImageSize, "LookupTexture::apply", "the image");
  // Every tap reads pixels (x0, y0) to (x0 + 1, y0 + 1) with x0 <= W - 2, y0 <= H - 2
  // (prepareMaps), so the image of mImageSize is never read outside.
  const cv::Mat src = image.isContinuous() ? image : image.clone();
  const int n = faceSize();
  if (out.empty() || out.size() != n || out.type() != CV_32FC3) out = Cubemap::create(n);
  const float* base = src.ptr<float>();
  const int row = 3 * mImageSize.width;
  cv::parallel_for_(cv::Range(0, 6 * n), [&](const cv::Range& r) {
    for (int i = r.start; i < r.end; ++i) {
      const int f = i / n, y = i % n;
      float* dst = out.faces[f].ptr<float>(y);
      const Tap* tap = mTaps[f].data() + static_cast<std::size_t>(y) * n;
      for (int x = 0; x < n; ++x) {
        const Tap t = tap[x];
        const float* p = base + t.offset;
        const float* q = p + row;
        const float a = 1.0f - t.wx, b = 1.0f - t.wy;
        for (int c = 0; c < 3; ++c) {
          dst[3 * x + c] = b * (a * p[c] + t.wx * p[3 + c]) + t.wy * (a * q[c] + t.wx * q[3 + c]);
        }
      }
    }
  });
}

Cubemap LookupTexture::apply(const cv::Mat& image) const {
  Cubemap out;
  apply(image, out);
  return out;
}

}  // namespace geomr
