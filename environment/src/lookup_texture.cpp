#include "geomr/environment/lookup_texture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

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

}  // namespace

LookupTexture LookupTexture::build(cv::Size imageSize, const SingleImageOptions& o) {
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
  // bilinear weights. Clamping the coordinates into [0, W - 1] x [0, H - 1] with x0 <= W - 2
  // reproduces BORDER_REPLICATE for the half pixel outside the centres.
  const int w = mImageSize.width, h = mImageSize.height;
  for (int f = 0; f < 6; ++f) {
    const cv::Mat& c = mCoordinates.faces[f];
    mTaps[f].resize(c.total());
    for (int y = 0; y < c.rows; ++y) {
      const cv::Vec2f* st = c.ptr<cv::Vec2f>(y);
      for (int x = 0; x < c.cols; ++x) {
        const float u = std::clamp(st[x][0] * w - 0.5f, 0.0f, w - 1.0f);
        const float v = std::clamp(st[x][1] * h - 0.5f, 0.0f, h - 1.0f);
        const int x0 = std::min(static_cast<int>(u), w - 2),
                  y0 = std::min(static_cast<int>(v), h - 2);
        mTaps[f][static_cast<std::size_t>(y) * c.cols + x] = {(y0 * w + x0) * 3, u - x0, v - y0};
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
  const fs::path p(path);
  const fs::path tmp = p.parent_path() / ("." + p.filename().string() + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    for (const cv::Mat& face : mCoordinates.faces) {
      for (int y = 0; y < face.rows; ++y) {
        out.write(reinterpret_cast<const char*>(face.ptr<float>(y)), face.cols * 2 * sizeof(float));
      }
    }
    if (!out) throw InputError("cannot write lookup texture '" + path + "'");
  }
  std::error_code ec;
  fs::rename(tmp, p, ec);
  if (ec)
    throw InputError("cannot rename '" + tmp.string() + "' to '" + path + "': " + ec.message());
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
  if (h.width <= 1 || h.height <= 1 || h.faceSize <= 0 || h.faceSize > 8192) {
    throw InputError("lookup texture '" + path + "': implausible header");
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
  lut.prepareMaps();
  return lut;
}

LookupTexture LookupTexture::loadOrBuild(cv::Size imageSize, const SingleImageOptions& o,
                                         const std::string& cacheDir, bool* loaded) {
  if (loaded) *loaded = false;
  if (cacheDir.empty()) return build(imageSize, o);
  const fs::path file = fs::path(cacheDir) / cacheFileName(imageSize, o);
  std::error_code ec;
  if (fs::is_regular_file(file, ec)) {
    try {
      LookupTexture lut = load(file.string());
      if (lut.imageSize() == imageSize && lut.faceSize() == o.faceSize &&
          std::abs(lut.centreFraction() - o.resolveCentreFraction(imageSize)) < 1e-9) {
        if (loaded) *loaded = true;
        return lut;
      }
    } catch (const InputError&) {
      // A damaged or foreign file is rebuilt and replaced below.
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
