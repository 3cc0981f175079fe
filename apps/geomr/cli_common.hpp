#pragma once
// Pieces every subcommand shares: source options, frame ranges, JSON of source info.

#include <memory>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/sources/frame_source.hpp"

namespace geomr::cli {

/// Command-line options that name and adjust a source.
struct SourceArgs {
  std::string spec;
  std::string colorIntrinsicsFile;
  std::string depthIntrinsicsFile;
  std::string extrinsicsFile;
  std::string calibrationFile;  ///< `geomr calibrate`'s JSON; the three files above override it
  std::string trajectoryFile;   ///< TUM trajectory supplying the poses (`geomr track` writes one)
  std::optional<double> depthScale;
  bool skipBadFrames = false;

  /// Registers SOURCE and the override flags on `command`.
  void addTo(CLI::App& command);
  /// Opens the source with the overrides applied.
  std::unique_ptr<FrameSource> open() const;
};

/// `--response`, `--camera-exposure`, `--white` of the commands that render (docs/design.md
/// section 7, "Camera response"): each given flag replaces that field of the scene file's
/// `camera:` section.
struct ResponseArgs {
  std::string curve;  ///< "srgb", "srgb+knee", "reinhard"; empty: the scene file's
  std::optional<float> cameraExposure, white;

  /// Registers the three flags on `command`.
  void addTo(CLI::App& command);
  /// `response` with the given flags applied.
  CameraResponse applyTo(CameraResponse response) const;
};

/// Parses "A:B" (half-open, 0-based; either side may be empty) into ReadOptions::first / last.
void parseFrameRange(const std::string& text, ReadOptions& options);

/// Frames `read` will visit in a source of known length (progress totals); empty when unknown.
std::optional<std::size_t> framesToRead(const SourceInfo& info, const ReadOptions& read);

nlohmann::json toJson(const CameraIntrinsics& k);
/// {"map", "crop", "fill", "filter", "total"} in milliseconds.
nlohmann::json toJson(const ConditioningTimings& t);
/// [x, y, width, height]
nlohmann::json toJson(const cv::Rect& r);
/// {"response", "camera_exposure", "white", "knee"}: the camera response a run used, as the
/// scene file's `camera:` section names it.
nlohmann::json toJson(const CameraResponse& r);
/// The keys of `geomr info --json` that come from SourceInfo alone.
nlohmann::json toJson(const SourceInfo& info);

/// The directory of bundled data (compiled-in default, or $GEOMR_DATA_DIR).
std::string bundledDataDir();

/// readPanorama() of `path`, with one warning on stderr (unless `quiet`) when negative values
/// were clamped to 0.
cv::Mat readPanoramaFile(const std::string& path, bool quiet);

}  // namespace geomr::cli
