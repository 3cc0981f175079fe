#pragma once
// Cube maps and equirectangular panoramas in GeoMR's world frame (docs/design.md section 1).
//
// World frame: OpenCV style, x right, y down, z forward; "up" is -Y. Directions are
// Eigen::Vector3f and need not be unit length unless stated. Colours are linear RGB radiance
// (CV_32FC3, channel 0 = R) unless stated; a sampled texel is a cv::Vec3f, the pixel type of
// those images.
//
// Cube faces follow OpenGL's order and orientation (+X, -X, +Y, -Y, +Z, -Z; OpenGL 4.6 core
// specification, table 8.19): texel (x, y) of face f (row y, column x) has face coordinates
// s = (x + 0.5) / N, t = (y + 0.5) / N, sc = 2s - 1, tc = 2t - 1, and direction
//   +X: ( 1, -tc, -sc)   -X: (-1, -tc,  sc)   +Y: ( sc,  1,  tc)
//   -Y: ( sc, -1, -tc)   +Z: ( sc, -tc,  1)   -Z: (-sc, -tc, -1)
// expressed in the world frame unchanged: a shader samples the cube map with the world-frame
// direction, with no flip. (So row 0 of the +Z face looks down, +Y, as OpenGL's table implies.)
// Upload each face's rows as stored (row 0 first, t near 0) to GL_TEXTURE_CUBE_MAP_POSITIVE_X + f.

#include <array>
#include <cstddef>
#include <string>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace geomr {

/// Cube face indices in OpenGL order.
enum CubeFace : int { kPosX = 0, kNegX = 1, kPosY = 2, kNegY = 3, kPosZ = 4, kNegZ = 5 };

/// Six square faces of one size, CV_32FC3 linear RGB (or any type the functions below accept:
/// CV_32FC1..CV_32FC4), OpenGL face order and orientation as described at the top of this file.
struct Cubemap {
  std::array<cv::Mat, 6> faces;

  /// Six faces of `size` x `size` texels of `type`, every texel set to `value`.
  static Cubemap create(int size, int type = CV_32FC3,
                        const cv::Scalar& value = cv::Scalar::all(0));
  /// Face edge length in texels (0 when empty).
  int size() const { return faces[0].cols; }
  int type() const { return faces[0].type(); }
  bool empty() const { return faces[0].empty(); }
  /// Deep copy.
  Cubemap clone() const;
  /// Throws PreconditionError naming `what` unless all six faces are square, non-empty, of one
  /// size and of one CV_32F type.
  void validate(const char* what) const;
};

/// World direction (not normalised: it lies on the unit cube) of face coordinates (s, t) of
/// `face`; s, t in [0, 1] inside the face, values outside extrapolate on the face's plane.
Eigen::Vector3f cubeFaceDirection(int face, float s, float t);
/// Unit direction through the centre of texel (x, y) of a face of `size` texels.
Eigen::Vector3f cubeTexelDirection(int face, int x, int y, int size);
/// The face a direction points into (largest |component|, ties as OpenGL: x before y before z)
/// and its face coordinates (s, t) in [0, 1]. Throws PreconditionError unless `d` is finite and
/// non-zero.
void cubeFaceCoords(const Eigen::Vector3f& d, int& face, float& s, float& t);

/// Solid angle (steradians) of texel (x, y) of a face of `size` texels (exact; the six faces sum
/// to 4 pi).
double cubeTexelSolidAngle(int x, int y, int size);

/// Bilinear sample of a CV_32FC3 cube map along direction `d`, seam-correct: texel neighbours
/// across a face edge are the adjacent face interpolated at the neighbour's extrapolated texel
/// centre (at a corner, on the face that centre points into), so there is no seam and no
/// clamp-to-edge artefact.
cv::Vec3f sampleCubemap(const Cubemap& cube, const Eigen::Vector3f& d);
/// As sampleCubemap for any CV_32FC1..4 cube map; writes `cube.faces[0].channels()` floats.
void sampleCubemap(const Cubemap& cube, const Eigen::Vector3f& d, float* out);
/// Nearest texel of direction `d`: face, column x and row y.
void cubeNearestTexel(const Eigen::Vector3f& d, int size, int& face, int& x, int& y);

/// World direction (unit) of continuous equirectangular pixel coordinates (u, v) of a W x H
/// panorama, pixel centres at integers (docs/design.md section 1): phi = 2 pi (u + 0.5) / W - pi,
/// theta = pi/2 - pi (v + 0.5) / H, d = (cos theta sin phi, -sin theta, cos theta cos phi).
Eigen::Vector3f equirectDirection(double u, double v, int width, int height);
/// Inverse of equirectDirection: continuous pixel coordinates (u in [-0.5, W - 0.5), v in
/// [-0.5, H - 0.5]) of direction `d` (non-zero).
void equirectCoords(const Eigen::Vector3f& d, int width, int height, double& u, double& v);
/// Bilinear sample of an equirectangular CV_32FC3 panorama at continuous pixel (u, v): u wraps
/// around, and a row above the top (below the bottom) continues over the pole (u + W/2). Throws
/// PreconditionError unless u and v are finite.
cv::Vec3f sampleEquirect(const cv::Mat& panorama, double u, double v);

/// Resamples an equirectangular panorama (W x H, W = 2H, CV_32FC3) to a cube map of `size`
/// texels per face. `supersample` x `supersample` bilinear samples per texel (1 = one sample at
/// the texel centre; use 2 or more when the faces are coarser than the panorama).
Cubemap equirectToCubemap(const cv::Mat& panorama, int size, int supersample = 1);
/// Resamples a cube map (any CV_32FC1..4) to an equirectangular panorama of width x width/2 with
/// seam-correct bilinear sampling.
cv::Mat cubemapToEquirect(const Cubemap& cube, int width);

/// The cube map seen through a rotation: texel with world direction d of the result holds
/// `cube` sampled (bilinear) at `sourceFromResult * d`. For a camera-frame cube map and a pose
/// with rotation R (camera-to-world), pass R^T to get the world-frame cube map.
Cubemap rotateCubemap(const Cubemap& cube, const Eigen::Matrix3f& sourceFromResult);

/// What readPanorama() changed in a file's pixels.
struct PanoramaReadStats {
  std::size_t negativeClamped = 0;  ///< channel values below 0 set to 0 (float files only)
};

/// Reads an equirectangular panorama (Radiance .hdr or OpenEXR .exr; EXR reading is enabled
/// in-process, docs/design.md section 1; 8-bit files are decoded from sRGB to linear) as CV_32FC3
/// linear RGB (channel 0 = R). Radiance is never negative: negative values (EXR) are clamped to
/// 0 and counted in `stats` (the caller says so). Throws InputError naming the file when it is
/// missing, unreadable, not 2H x H, or holds NaN or infinite values (their count and the first
/// pixel in the message).
cv::Mat readPanorama(const std::string& path, PanoramaReadStats* stats = nullptr);

}  // namespace geomr
