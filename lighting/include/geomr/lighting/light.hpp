#pragma once
// Lights and environments of a mixed-reality scene (docs/design.md section 7). World frame unless
// noted.

#include <array>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace geomr {

/// A light. Radiometry: the radiance a white Lambertian surface facing a directional light
/// returns is intensity / pi (intensity = illuminance E in GeoMR's linear radiance units); point
/// and spot lights give E = intensity / d^2 (d in metres), windowed to 0 at `range`. An area light
/// is a rectangle of `size` (metres, along two axes perpendicular to `direction`) centred at
/// `position`, emitting radiance `intensity` x `color` to the side `direction` points to, without
/// shadows, shaded by linearly transformed cosines (ltc.hpp). Directional, spot and point lights
/// cast shadows of both worlds (docs/design.md section 7): shadow maps for directional and spot
/// lights, cube shadow maps for point lights (casters up to `range` from the light), at most 4
/// shadowed lights of the three kinds together per scene.
struct Light {
  enum class Type { Directional, Point, Spot, Area };
  Type type = Type::Directional;
  Eigen::Vector3f color{1.0f, 1.0f, 1.0f};  ///< linear RGB
  float intensity = 1.0f;
  Eigen::Vector3f direction{0.0f, 1.0f, 0.0f};  ///< direction of travel (directional, spot)
  Eigen::Vector3f position{0.0f, 0.0f, 0.0f};   ///< metres (point, spot)
  float range = 10.0f;                          ///< metres, > 0 (point, spot)
  float innerAngle = 0.3f;                      ///< spot half-angle of full intensity, radians
  float outerAngle = 0.5f;           ///< spot half-angle where it reaches 0, radians (< pi/2)
  Eigen::Vector2f size{0.5f, 0.5f};  ///< area: width, height in metres
  bool shadows = true;               ///< directional, spot and point lights (area lights: none)

  /// Throws PreconditionError naming `what` on non-finite or out-of-range values.
  void validate(const char* what) const;
};

/// Prefiltered image-based lighting in the layout of the IBL module (lighting/cubemap.hpp):
/// faces CV_32FC3 linear RGB, square, OpenGL face order +X, -X, +Y, -Y, +Z, -Z, sampled with
/// world-frame directions. specular[i] is the mip of perceptual roughness i / (n - 1);
/// irradiance is the diffuse term (diffuse radiance = albedo x irradiance(n));
/// dfg 128 x 128 CV_32FC3: R = A, G = B (E = f0 A + B), column: n.v, row: roughness.
struct EnvironmentMaps {
  std::vector<std::array<cv::Mat, 6>> specular;
  std::array<cv::Mat, 6> irradiance;
  cv::Mat dfg;
};

/// What lights surfaces besides the punctual lights.
struct Environment {
  enum class Source {
    Constant,     ///< radiance `radiance` from every direction
    CameraImage,  ///< the current camera image: mean as diffuse, projected image as reflections
    Maps,         ///< `maps` (prefiltered cube maps)
  };
  Source source = Source::CameraImage;
  Eigen::Vector3f radiance{0.0f, 0.0f, 0.0f};  ///< Constant: linear radiance
  float intensity = 1.0f;                      ///< scales whatever the source gives
  std::shared_ptr<const EnvironmentMaps> maps;
};

}  // namespace geomr
