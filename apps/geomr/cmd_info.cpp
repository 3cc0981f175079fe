// geomr info SOURCE [--json] [--max-frames N]

#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "progress.hpp"
#include "report_meta.hpp"

namespace geomr::cli {

namespace {

struct InfoArgs {
  SourceArgs source;
  bool json = false;
  std::optional<std::size_t> maxFrames;
};

nlohmann::json describe(FrameSource& source, const InfoArgs& args, const GlobalArgs& global) {
  nlohmann::json j = toJson(source.info());
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  read.last = args.maxFrames;
  if (!read.last && !source.info().frameCount) {
    throw InputError("source '" + source.info().location +
                     "' is a live stream: pass --max-frames to bound the scan");
  }
  double validSum = 0.0;
  Progress progress("info", read.last ? read.last : source.info().frameCount, global.quiet);
  const ReadSummary summary = readFrames(
      source, read,
      [&](const RgbdFrame& frame) {
        validSum += frame.validDepthFraction();
        progress.update(frame.index + 1);
        return true;
      },
      [&](const FrameError& e) {
        if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
      });
  progress.finish();
  j["frames_read"] = summary.framesRead;
  j["frames_skipped"] = summary.framesSkipped;
  j["valid_depth_fraction"] = (source.info().hasDepth && summary.framesRead > 0)
                                  ? nlohmann::json(validSum / summary.framesRead)
                                  : nlohmann::json(nullptr);
  if (!source.info().frameCount) j["frames"] = summary.framesRead + summary.framesSkipped;
  return j;
}

void printText(const nlohmann::json& j) {
  auto camera = [](const nlohmann::json& k) {
    std::ostringstream s;
    s << k["width"].get<int>() << " x " << k["height"].get<int>() << ", fx " << k["fx"] << ", fy "
      << k["fy"] << ", cx " << k["cx"] << ", cy " << k["cy"];
    if (k.contains("distortion")) s << ", distortion " << k["distortion"];
    return s.str();
  };
  std::cout << "format:       " << j["format"].get<std::string>() << "\n"
            << "location:     " << j["location"].get<std::string>() << "\n"
            << "frames:       " << j["frames"] << " (" << j["frames_read"] << " read, "
            << j["frames_skipped"] << " skipped)\n"
            << "colour:       " << camera(j["color"]) << "\n";
  if (!j["depth"].is_null()) {
    std::cout << "depth:        " << camera(j["depth"]) << "\n"
              << "depth scale:  " << j["depth_scale"] << " units per metre\n";
    if (!j["valid_depth_fraction"].is_null()) {
      std::cout << "valid depth:  " << std::fixed << std::setprecision(1)
                << 100.0 * j["valid_depth_fraction"].get<double>() << " %\n";
    }
  } else {
    std::cout << "depth:        none (colour-only)\n";
  }
  std::cout << "poses:        " << (j["has_poses"].get<bool>() ? "yes" : "no") << "\n";
  std::cout << "timestamps:   "
            << (j["has_timestamps"].get<bool>() ? "yes" : "no (trajectories use frame numbers)")
            << "\n";
}

}  // namespace

void addInfoCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<InfoArgs>();
  CLI::App* cmd = app.add_subcommand(
      "info", "Describe a source: format, frames, intrinsics, depth scale, poses, valid depth");
  args->source.addTo(*cmd);
  cmd->add_flag("--json", args->json, "Print one JSON object to stdout");
  cmd->add_option("--max-frames", args->maxFrames,
                  "Scan at most N frames for valid_depth_fraction, 1 to 10^9 (default: all)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000000000}));
  cmd->callback([args, &global] {
    std::unique_ptr<FrameSource> source = args->source.open();
    nlohmann::json j = describe(*source, *args, global);
    if (args->json) {
      addReportMeta(j);
      std::cout << j.dump(2) << std::endl;
    } else {
      printText(j);
    }
  });
}

}  // namespace geomr::cli
