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

class LookupTexture {
 public:
  /// Computes the table for camera images of `imageSize` pixels.
  static LookupTexture build(cv::Size imageSize, const SingleImageOptions& options = {});
  /// Loads the table from `cacheDir` when a file with these parameters is there and valid,
  /// otherwise builds it and saves it there (atomically; the folder is created). `loaded` (may be
  /// null) tells which happened. An empty `cacheDir` only builds.
  static LookupTexture loadOrBuild(cv::Size imageSize, const SingleImageOptions& options,
                                   const std::string& cacheDir, bool* loaded = nullptr);
  /// The file name the cache uses for these parameters, e.g. "lut-640x480-f0.8500-512.geomrlut".
  static std::string cacheFileName(cv::Size imageSize, const SingleImageOptions& options);

  /// Binary file: magic "GEOMRLUT", version, image width and height, face size, f, then the six
  /// faces of two float32 per texel (the RG16F texture's content at full precision; upload as
  /// RG16F in GL). Throws InputError when writing fails.
  void save(const std::string& path) const;
  /// Throws InputError naming the file when it is missing, truncated or not a GeoMR LUT.
  static LookupTexture load(const std::string& path);

  /// Per face CV_32FC2: normalised texture coordinates (s, t) into the camera image, s = (u + 0.5)
  /// / width, t = (v + 0.5) / height for pixel coordinates (u, v): what the GL texture holds.
  const Cubemap& coordinates() const { return mCoordinates; }
  cv::Size imageSize() const { return mImageSize; }
  int faceSize() const { return mCoordinates.size(); }
  double centreFraction() const { return mCentreFraction; }

  /// The camera-frame cube map of `image` (CV_32FC3 of imageSize()): one bilinear fetch per texel
  /// (pixel offset and weights prepared once; border replicated). `out` is reused when it fits.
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
