#pragma once
// Rendering a scene file over its source: shared by `geomr render`, `geomr demo` and `geomr live`.

#include <cstddef>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "scene_file.hpp"

namespace geomr::cli {

/// The file format of the frames and AOVs of render and live (`--format`).
enum class ImageFormat {
  Png,  ///< 8 bits: frame_i.png (the display picture), the AOVs of `geomr render --aov`
  Exr,  ///< 32-bit float: frame_i.exr (linearComposite()), aov/<name>_i.exr
};

struct RenderRunOptions {
  std::string out;                    ///< output folder
  std::optional<std::string> source;  ///< replaces the scene file's source
  std::string frames;                 ///< "A:B", replaces the scene file's range
  std::string poses;                  ///< "given" or "estimate", replaces the scene file's
  std::string video;                  ///< MP4 path, empty: none
  bool aov = false;
  std::string stats;          ///< JSON path, empty: none
  std::optional<double> fps;  ///< of the video; unset: the source's (SourceInfo::frameRate)
  ImageFormat format = ImageFormat::Png;
  ResponseArgs response;  ///< replaces the scene file's camera: section
};

/// "frame_000012.png": the numbered image files of render, demo and live.
std::string numberedFrameName(std::size_t index, const char* stem = "frame",
                              const char* extension = "png");

/// The linear HDR composite of `--format exr` (CV_32FC3 RGB): RenderOutput::hdr times the
/// frame's display exposure, so an untouched real pixel holds the camera pixel's radiance under
/// the camera response (RenderOptions::camera) in every frame, whatever the (automatic)
/// exposure, and frame_i.png is this image through the response's forward and sRGB encoding.
/// `r` must have been rendered with AOVs (its hdr is empty otherwise: PreconditionError).
cv::Mat linearComposite(const RenderOutput& r);

/// The composite of frame `index` into `dir`: frame_i.png (RenderOutput::image) or frame_i.exr
/// (linearComposite()), written atomically.
void writeFrameImage(const std::string& dir, std::size_t index, const RenderOutput& r,
                     ImageFormat format);

/// Registers `--format png|exr` on `command` into `format`; `what` names what exr writes.
void addFormatOption(CLI::App& command, ImageFormat& format, const std::string& what);
/// Registers `--fps` (1 to 240; unset: the source's rate) on `command` into `fps`.
void addFpsOption(CLI::App& command, std::optional<double>& fps);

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
