#pragma once
// Rendering a scene file over its source: shared by `geomr render`, `geomr demo` and `geomr live`.

#include <cstddef>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "scene_file.hpp"

namespace geomr::cli {

struct RenderRunOptions {
  std::string out;                    ///< output folder
  std::optional<std::string> source;  ///< replaces the scene file's source
  std::string frames;                 ///< "A:B", replaces the scene file's range
  std::string poses;                  ///< "given" or "estimate", replaces the scene file's
  std::string video;                  ///< MP4 path, empty: none
  bool aov = false;
  std::string stats;  ///< JSON path, empty: none
  double fps = 10.0;  ///< of the video
};

/// "frame_000012.png": the numbered image files of render, demo and live.
std::string numberedFrameName(std::size_t index, const char* stem = "frame");

/// The frames of a run over `file`'s source: the scene file's `frames: [A, B]`, replaced by
/// `frames` ("A:B", the --frames flag) when it is not empty.
ReadOptions sceneFrameRange(const SceneFile& file, const std::string& frames);

/// Applies the pose rule of every command that renders a source (docs/design.md section 5):
/// `poses` ("given", "estimate" or empty: given when the source has poses, else estimate);
/// estimate makes tracking and fusion the pipeline's first stage. Throws InputError when given
/// poses are asked of a source without any. Returns whether poses are estimated.
bool applyPoses(MixedRealityPipelineOptions& options, const std::string& poses,
                const SourceInfo& info, const std::string& spec);

/// Renders every frame; returns the statistics (also written to `stats` when set).
nlohmann::json runRender(const SceneFile& scene, const RenderRunOptions& options,
                         const GlobalArgs& global);

}  // namespace geomr::cli
