#pragma once
// Main light estimation from RGB-D (docs/design.md section 7): a directional light and an ambient
// term fitted to the camera intensity of real surfaces with known normals.

#include <optional>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geomr/lighting/camera_response.hpp"

namespace geomr {

/// Model (Lambertian, unknown constant albedo rho): I_p = a + b max(0, n_p . l), with
/// a = rho L_ambient and b = rho E / pi, I_p the luminance of the camera pixel's radiance
/// (CameraResponse::pixelRadiance). Fitted by Ceres with a Cauchy loss over a pixel grid, from
/// several starts.
struct LightEstimationOptions {
  int stride = 12;             ///< pixel step of the sample grid
  float cauchyScale = 0.05f;   ///< residual scale of the robust loss (radiance units)
  float assumedAlbedo = 0.5f;  ///< rho used to turn (a, b) into radiometric values
  float smoothing = 0.3f;      ///< share of the new estimate per update (temporal smoothing)
  CameraResponse camera;       ///< linearises the camera image
  int minSamples = 200;

  void validate() const;  ///< throws PreconditionError
};

struct LightEstimate {
  Eigen::Vector3f towardsLight;  ///< unit, camera frame (the light travels along -towardsLight)
  float illuminance = 0.0f;      ///< E = pi b / rho
  float ambientRadiance = 0.0f;  ///< a / rho
  /// E for a given ambient radiance: E = pi (b / a) L_ambient keeps the fitted direct-to-ambient
  /// balance (the shadow ratio (a + v b cos) / (a + b cos) of the fit) whatever rho is.
  float illuminanceForAmbient(float ambient) const {
    return a > 1e-6f ? 3.14159265f * b / a * ambient : illuminance;
  }
  float a = 0.0f, b = 0.0f;  ///< fitted model terms
  double finalCost = 0.0;
  int samples = 0;
};

/// One fit. `color` CV_8UC3 RGB sRGB, `depth` CV_32FC1 (0 invalid), `normals` CV_32FC3 camera
/// frame. Returns nullopt when too few samples or no start converges.
/// Five start directions spread over the upper hemisphere are tried, plus `start` (a
/// camera-frame direction towards the light, e.g. the previous frame's); the lowest cost wins.
std::optional<LightEstimate> estimateMainLight(const cv::Mat& color, const cv::Mat& depth,
                                               const cv::Mat& normals,
                                               const LightEstimationOptions& options = {},
                                               const std::optional<Eigen::Vector3f>& start = {});

/// Temporally smoothed estimates in the world frame (the direction is smoothed on the sphere).
class MainLightTracker {
 public:
  explicit MainLightTracker(const LightEstimationOptions& options = {});
  /// Fits the frame and blends the result into the running estimate; `cameraToWorldRotation`
  /// turns the camera-frame direction into the world frame. Returns the running estimate
  /// (towardsLight in the world frame), or nullopt before the first successful fit.
  std::optional<LightEstimate> update(const cv::Mat& color, const cv::Mat& depth,
                                      const cv::Mat& normals,
                                      const Eigen::Matrix3f& cameraToWorldRotation);

 private:
  LightEstimationOptions mOptions;
  std::optional<LightEstimate> mState;
};

}  // namespace geomr
