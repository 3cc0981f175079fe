// geomr condition SOURCE --out DIR [--frames A:B] [--config FILE]

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "config_reader.hpp"
#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/conditioning/edge_alignment.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/normals/plane_blended_normals.hpp"
#include "progress.hpp"
#include "report_meta.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

struct ConditionArgs {
  SourceArgs source;
  std::string out;
  std::string frames;
  std::string config;
};

std::string indexed(const fs::path& dir, const char* stem, std::size_t index,
                    const char* extension = "png") {
  char name[64];
  std::snprintf(name, sizeof name, "%s_%06zu.%s", stem, index, extension);
  return (dir / name).string();
}

/// planes_i.json: the tracked planes of one frame, camera frame.
json planesJson(std::size_t index, const PlaneDetection& planes) {
  json list = json::array();
  for (const Plane& p : planes.planes) {
    list.push_back({{"id", p.id},
                    {"normal", {p.normal[0], p.normal[1], p.normal[2]}},
                    {"offset", p.offset},
                    {"inliers", p.inliers},
                    {"rms_distance", p.rmsDistance}});
  }
  return {{"frame", index}, {"frame_of_reference", "camera"}, {"planes", list}};
}

/// Edge alignment of one frame (docs/design.md section 3, "edge-alignment check"): raw depth as
/// if registered (NaN when its size differs from colour's), depth mapped into colour, and that
/// depth after the conditioner's edge refinement (NaN when refinement is off).
struct FrameEdgeAlignment {
  std::size_t frame = 0;
  double raw = 0.0, mapped = 0.0, refined = 0.0;
};

FrameEdgeAlignment measureFrame(const RgbdFrame& frame, const DepthConditionerOptions& options) {
  const cv::Mat distance = colorEdgeDistance(frame.color);
  FrameEdgeAlignment a{frame.index, std::nan(""), std::nan(""), std::nan("")};
  if (frame.depth.size() == frame.color.size()) {
    a.raw = contourAlignment(occludingContours(frame.depth), distance).meanDistancePx;
  }
  MappedDepth mapped = mapDepthToColor(frame.depth, frame.depthIntrinsics, frame.colorIntrinsics,
                                       frame.depthToColor);
  a.mapped = contourAlignment(occludingContours(mapped.depth), distance).meanDistancePx;
  if (options.refineEdges) {
    refineDepthEdges(mapped.depth, mapped.label, frame.color, options.refinement);
    a.refined = contourAlignment(occludingContours(mapped.depth), distance).meanDistancePx;
  }
  return a;
}

/// stats.json's edge_alignment_px: per frame and the mean over frames where it is defined.
json edgeAlignmentJson(const std::vector<FrameEdgeAlignment>& frames) {
  json perFrame = json::array();
  double sumRaw = 0.0, sumMapped = 0.0, sumRefined = 0.0;
  int nRaw = 0, nMapped = 0, nRefined = 0;
  for (const FrameEdgeAlignment& a : frames) {
    perFrame.push_back({{"frame", a.frame},
                        {"raw", a.raw},
                        {"mapped", a.mapped},
                        {"refined", a.refined}});  // NaN: null
    if (std::isfinite(a.raw)) sumRaw += a.raw, ++nRaw;
    if (std::isfinite(a.mapped)) sumMapped += a.mapped, ++nMapped;
    if (std::isfinite(a.refined)) sumRefined += a.refined, ++nRefined;
  }
  const auto mean = [](double sum, int n) { return n > 0 ? json(sum / n) : json(nullptr); };
  return {{"per_frame", perFrame},
          {"mean",
           {{"raw", mean(sumRaw, nRaw)},
            {"mapped", mean(sumMapped, nMapped)},
            {"refined", mean(sumRefined, nRefined)}}}};
}

void runCondition(const ConditionArgs& args, const GlobalArgs& global) {
  DepthConditioner conditioner(readConditionConfig(args.config));
  std::unique_ptr<FrameSource> source = args.source.open();
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);
  if (!source->info().hasDepth) {
    throw InputError("source '" + args.source.spec + "' has no depth to condition");
  }
  const fs::path out(args.out);
  fs::create_directories(out);

  const std::optional<std::size_t> total = framesToRead(source->info(), read);
  Progress progress("condition", total, global.quiet);
  ConditioningTimings sum;
  PlaneBlendedNormals normals;
  double normalsMs = 0.0;
  std::optional<CameraIntrinsics> intrinsics;
  std::vector<FrameEdgeAlignment> alignment;
  std::size_t done = 0;
  const ReadSummary summary = readFrames(
      *source, read,
      [&](const RgbdFrame& frame) {
        const ConditionedFrame c = conditioner.process(frame);
        cv::Mat mm;
        c.depth.convertTo(mm, CV_16U, 1000.0);  // saturates past 65.535 m
        writeImageAtomic(indexed(out, "depth", c.index), mm, false);
        writeImageAtomic(indexed(out, "valid", c.index), c.validity(), false);
        writeImageAtomic(indexed(out, "color", c.index), c.color);
        const PlaneBlendedNormals::Result n =
            normals.process(c.depth, c.intrinsics, c.cameraToWorld);
        writeImageAtomic(indexed(out, "normals", c.index, "exr"), n.normals);  // file RGB = xyz
        writeTextAtomic(indexed(out, "planes", c.index, "json"),
                        planesJson(c.index, n.planes).dump(2) + "\n");
        normalsMs += n.normalsMs + n.planesMs + n.blendMs;
        intrinsics = c.intrinsics;
        alignment.push_back(measureFrame(frame, conditioner.options()));
        sum += c.timings;
        progress.update(++done);
        return true;
      },
      [&](const FrameError& e) {
        if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
      });
  progress.finish();
  if (!intrinsics) throw InputError("no frame of '" + args.source.spec + "' could be conditioned");
  json k = toJson(*intrinsics);
  k["crop"] = toJson(*conditioner.crop());
  writeTextAtomic((out / "intrinsics.json").string(), k.dump(2) + "\n");
  const ConditioningTimings mean = sum / static_cast<double>(summary.framesRead);
  json stats = {{"frames", summary.framesRead},
                {"frames_skipped", summary.framesSkipped},
                {"ms_per_frame", toJson(mean)},
                {"normals_ms_per_frame", normalsMs / static_cast<double>(summary.framesRead)},
                {"edge_alignment_px", edgeAlignmentJson(alignment)}};
  addReportMeta(stats);
  writeTextAtomic((out / "stats.json").string(), stats.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "condition: " << summary.framesRead << " frames, " << mean.totalMs
              << " ms per frame (map " << mean.mapMs << ", refine " << mean.refineMs << ", fill "
              << mean.fillMs << ", filter " << mean.filterMs << ")\n";
  }
}

}  // namespace

void addConditionCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<ConditionArgs>();
  CLI::App* cmd = app.add_subcommand(
      "condition",
      "Map depth to colour, crop, fill holes and smooth (guided filter), estimate normals, track "
      "planes and blend; write per frame depth_i.png (uint16 mm), valid_i.png (0/128/255), "
      "color_i.png, normals_i.exr (plane-blended normals, float RGB = camera-frame x, y, z), "
      "planes_i.json (normal, offset, inliers per plane), plus intrinsics.json and stats.json");
  args->source.addTo(*cmd);
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->add_option("--config", args->config,
                  "Options of the stages, YAML or JSON (the keys of a scene file's conditioning: "
                  "section, see README)");
  cmd->callback([args, &global] { runCondition(*args, global); });
}

}  // namespace geomr::cli
