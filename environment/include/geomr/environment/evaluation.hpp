#pragma once
// Synthetic camera sequences from a real HDR panorama and the comparison of an estimated
// panorama against it: the test bed of `geomr env-eval` and the environment tests.

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/core/camera.hpp"
#include "geomr/core/rigid_transform.hpp"
#include "geomr/lighting/camera_response.hpp"

namespace geomr {

/// What a synthetic camera looks at, as camera-to-world poses (world up = -Y).
enum class CameraPath {
  Rotation,             ///< camera at the origin; rings of yaw at seven pitches cover the sphere
  RotationTranslation,  ///< the same rotations while the camera wanders up to 0.5 m off the origin
  HandHeld,             ///< one 360-degree yaw sweep, pitch within +-15 degrees, 5 cm jitter:
                        ///< ceiling and floor stay unseen
};
/// "rotation", "translation", "handheld".
const char* toString(CameraPath path);
/// `frames` poses along the path (deterministic for a seed).
std::vector<RigidTransform> makeCameraPath(CameraPath path, int frames, std::uint32_t seed = 1);

/// Rotation of a camera with yaw about world -Y (positive turns +Z towards +X) and pitch
/// (positive looks up, towards -Y), radians: camera-to-world.
Eigen::Matrix3d yawPitchRotation(double yaw, double pitch);

/// The picture a pinhole camera (`k`, pose camera-to-world) takes of `panorama` (equirectangular,
/// CV_32FC3 linear RGB, world frame): each pixel ray meets a sphere of `sphereRadius` metres
/// around the origin (infinity: the panorama is at infinity, only rotation matters), which carries
/// the panorama; `supersample`^2 rays per pixel; then the camera response `camera`
/// (CameraResponse::toDisplay) and sRGB into CV_8UC3 RGB. Throws PreconditionError unless the
/// intrinsics have a positive size, finite focal lengths > 0 and a finite principal point, and the
/// pose a rotation and a finite translation.
cv::Mat renderCameraView(const cv::Mat& panorama, const CameraIntrinsics& k,
                         const RigidTransform& cameraToWorld, const CameraResponse& camera,
                         double sphereRadius = std::numeric_limits<double>::infinity(),
                         int supersample = 2);

/// An exposure that maps the solid-angle-weighted geometric mean luminance of `panorama` to 0.18
/// (Reinhard's key): the fixed exposure of an evaluation.
float autoExposure(const cv::Mat& panorama);

struct PanoramaComparison {
  double coverage = 0.0;  ///< solid-angle share of texels with coverage >= the threshold
  double psnr = 0.0;      ///< dB over those texels, on tone-mapped [0, 1] RGB
  double ssim = 0.0;      ///< mean SSIM (11 x 11 Gaussian, sigma 1.5, per channel) over them
};

/// Compares two equirectangular panoramas of one size (CV_32FC3 linear), both tone-mapped with
/// `display` (sRGB, [0, 1]), over the pixels where `coverage` (CV_32FC1, same size, may be empty
/// for "all") is >= minCoverage, every pixel weighted by its solid angle (cos latitude).
PanoramaComparison comparePanoramas(const cv::Mat& estimate, const cv::Mat& truth,
                                    const cv::Mat& coverage, const CameraResponse& display,
                                    float minCoverage = 0.5f);

}  // namespace geomr
