#pragma once
// The YAML scene file of `geomr render` (docs/design.md section 11). Unknown keys and wrong types
// are InputErrors naming the file and line.

#include <optional>
#include <string>

#include "geomr/pipeline/mixed_reality_pipeline.hpp"

namespace geomr::cli {

struct SceneFile {
  std::string path;    ///< the file read
  std::string source;  ///< source string (resolved against the file's folder when relative)
  std::optional<std::size_t> firstFrame, lastFrame;  ///< `frames: [A, B]`, half-open
  /// `poses: given|estimate`; empty: given when the source has poses, else estimate.
  std::string poses;
  /// Objects, lights and manipulations in the world frame (the source's pose frame), real
  /// surfaces and their regions, and the lights of `type: estimated`.
  MixedRealityScene scene;
  /// `conditioning:`, `normals:`, `render:`, and `environment: {type: estimated, method, size,
  /// every, backend}` (estimatedEnvironment: the environment is estimated from the camera frames,
  /// docs/design.md section 9, and prefiltered into the light probe, docs/design.md section 8,
  /// every `every` frames).
  MixedRealityPipelineOptions options;
};

/// Reads and validates a scene file. Throws InputError "FILE:LINE: message" on bad content.
SceneFile readSceneFile(const std::string& path);

}  // namespace geomr::cli
