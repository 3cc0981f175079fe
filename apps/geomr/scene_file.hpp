#pragma once
// The YAML scene file of `geomr render` (docs/design.md section 11). Unknown keys and wrong types
// are InputErrors naming the file and line.

#include <optional>
#include <string>

#include "geomr/environment/environment_estimator.hpp"
#include "geomr/lighting/renderer.hpp"

namespace geomr::cli {

/// A real-material region given by a pixel rectangle of the output image.
struct SceneRegion {
  cv::Rect rect;
  RealMaterial material;
};

struct SceneFile {
  std::string path;    ///< the file read
  std::string source;  ///< source string (resolved against the file's folder when relative)
  std::optional<std::size_t> firstFrame, lastFrame;  ///< `frames: [A, B]`, half-open
  RenderScene scene;  ///< objects in the world frame (the source's pose frame)
  std::vector<SceneRegion> regions;
  RenderOptions options;
  /// Lights of `type: estimated` (index into scene.lights): fitted per frame from RGB-D.
  std::vector<std::size_t> estimatedLights;
  /// `environment: {type: estimated, method, size, every}`: the environment is estimated from
  /// the camera frames (docs/design.md section 9) and prefiltered into the light probe
  /// (docs/design.md section 8) every `every` frames.
  struct EstimatedEnvironment {
    EnvironmentMethod method = EnvironmentMethod::StitchLut;
    int faceSize = 64;  ///< texels per cube face of the estimate and of the specular mip 0
    int every = 4;      ///< frames between refilters (the estimate itself takes every frame)
    EnvironmentBackend backend = EnvironmentBackend::Cpu;  ///< LUT and stitching on CPU or GL
  };
  std::optional<EstimatedEnvironment> estimatedEnvironment;
};

/// Reads and validates a scene file. Throws InputError "FILE:LINE: message" on bad content.
SceneFile readSceneFile(const std::string& path);

}  // namespace geomr::cli
