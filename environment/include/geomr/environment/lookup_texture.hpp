#pragma once
// The lookup-texture method (docs/design.md section 9.2): the single-image mapping precomputed once
// as a cube map of texture coordinates into the camera image; every frame is then one bilinear
// fetch per texel. Same output as estimateSingleImage (same homographies, same bilinear weights).

#include <array>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/environment/single_image.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr {

/// What LookupTexture::loadOrBuild did with its cache file.
struct LutCacheStatus {
  std::string file;     ///< the cache file (empty without a cache folder)
  bool loaded = false;  ///< the table came from `file`
  /// Why `file` was rejected when it was there but damaged (truncated, a foreign header,
  /// coordinates that are not finite or out of range), naming the file; the table was then
  /// rebuilt and `file` replaced. Empty otherwise (also when the file was absent or made for
  /// other parameters).
  std::string damage;
};

class LookupTexture {
 public:
  /// Computes the table for camera images of `imageSize` pixels (at least 2 x 2, 3 W H < 2^31;
  /// PreconditionError otherwise).
  static LookupTexture build(cv::Size imageSize, const SingleImageOptions& options = {});
  /// Loads the table from `cacheDir` when a file with these parameters is there and valid,
  /// otherwise builds it and saves it there (atomically; the folder is created). `status` (may be
  /// null) tells which happened, and why a damaged file was replaced. An empty `cacheDir` only
  /// builds.
  static LookupTexture loadOrBuild(cv::Size imageSize, const SingleImageOptions& options,
                                   const std::string& cacheDir, LutCacheStatus* status = nullptr);
  /// The file name the cache uses for these parameters, e.g. "lut-640x480-f0.8500-512.geomrlut".
  static std::string cacheFileName(cv::Size imageSize, const SingleImageOptions& options);

  /// Binary file: magic "GEOMRLUT", version, image width and height, face size, f, then the six
  /// faces of two float32 per texel (the RG16F texture's content at full precision; upload as
  /// RG16F in GL). Throws InputError when writing fails.
  void save(const std::string& path) const;
  /// Throws InputError naming the file when it is missing, truncated, not a GeoMR LUT, or holds a
  /// coordinate that is not finite or outside [-1, 2] (a valid table's lie in [0, 1]).
  static LookupTexture load(const std::string& path);

  /// Per face CV_32FC2: normalised texture coordinates (s, t) into the camera image, s = (u + 0.5)
  /// / width, t = (v + 0.5) / height for pixel coordinates (u, v): what the GL texture holds.
  const Cubemap& coordinates() const { return mCoordinates; }
  cv::Size imageSize() const { return mImageSize; }
  int faceSize() const { return mCoordinates.size(); }
  double centreFraction() const { return mCentreFraction; }

  /// The camera-frame cube map of `image` (CV_32FC3 of imageSize()): one bilinear fetch per texel
  /// (pixel offset and weights prepared once; border replicated; never outside the image, whatever
  /// the table holds). `out` is reused when it fits.
  void apply(const cv::Mat& image, Cubemap& out) const;
  Cubemap apply(const cv::Mat& image) const;

 private:
  void prepareMaps();

  Cubemap mCoordinates;
  cv::Size mImageSize;
  double mCentreFraction = 0.0;
  struct Tap {
    int offset;    // float index of the top-left pixel
    float wx, wy;  // bilinear weights of the right / lower neighbours
  };
  std::array<std::vector<Tap>, 6> mTaps;
};

}  // namespace geomr
