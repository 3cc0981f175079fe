// geomr demo [--out DIR]: the furthest pipeline that exists, on the data bundled in the repository.

#include <filesystem>
#include <iostream>
#include <memory>

#include <opencv2/imgproc.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/reconstruction/depth_conditioner.hpp"
#include "geomr/reconstruction/edge_alignment.hpp"
#include "geomr/reconstruction/error.hpp"
#include "geomr/reconstruction/image_io.hpp"
#include "geomr/reconstruction/visualize.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;

struct DemoArgs {
  std::string out = "geomr-demo";
  std::string data;
};

/// Bundled sources, relative to the data folder, and how many frames of each go on the sheet.
struct DemoSource {
  const char* path;
  std::size_t sheetFrames;
};
constexpr DemoSource kDemoSources[] = {{"rgbd/7scenes-redkitchen", 4},
                                       {"rgbd/oni/kinect-v1-12frames.oni", 2},
                                       {"rgbd/single/tum", 1},
                                       {"rgbd/single/nyu", 1},
                                       {"rgbd/single/sun", 1}};

void runDemo(const DemoArgs& args, const GlobalArgs& global) {
  const std::string data = args.data.empty() ? bundledDataDir() : args.data;
  fs::create_directories(args.out);
  nlohmann::json report = nlohmann::json::array();
  std::vector<ContactTile> tiles;
  for (const auto& demo : kDemoSources) {
    const std::string spec = (fs::path(data) / demo.path).string();
    std::unique_ptr<FrameSource> source = openSource(spec);
    nlohmann::json j = toJson(source->info());
    const std::size_t count = source->info().frameCount.value_or(demo.sheetFrames);
    const std::size_t step = std::max<std::size_t>(1, count / demo.sheetFrames);
    double validSum = 0.0;
    std::size_t read = 0;
    readFrames(*source, ReadOptions{}, [&](const RgbdFrame& frame) {
      validSum += frame.validDepthFraction();
      ++read;
      if (frame.index % step == 0 && frame.index / step < demo.sheetFrames) {
        const std::string caption = source->info().format + " #" + std::to_string(frame.index);
        tiles.push_back({frame.color, caption + " colour"});
        tiles.push_back({colorizeDepth(frame.depth, 0.4f, 5.0f), caption + " depth"});
      }
      return true;
    });
    j["frames_read"] = read;
    j["valid_depth_fraction"] = read ? validSum / read : 0.0;
    if (!global.quiet) {
      std::cerr << "demo: " << source->info().format << " '" << demo.path << "': " << read
                << " frames, "
                << static_cast<int>(100.0 * validSum / std::max<std::size_t>(read, 1))
                << " % valid depth\n";
    }
    report.push_back(std::move(j));
  }

  // Depth conditioning (SPEC 3): a registered sequence and the unregistered, distorted NYU frame.
  nlohmann::json conditioning = nlohmann::json::array();
  for (const char* path : {"rgbd/7scenes-redkitchen", "rgbd/single/nyu"}) {
    std::unique_ptr<FrameSource> source = openSource((fs::path(data) / path).string());
    DepthConditioner conditioner;
    ConditioningTimings sum;
    std::size_t frames = 0;
    readFrames(*source, ReadOptions{}, [&](const RgbdFrame& frame) {
      const ConditionedFrame c = conditioner.process(frame);
      if (frames == 0) {
        const std::string caption = source->info().format + " #0 conditioned";
        tiles.push_back({colorizeDepth(c.depth, 0.4f, 5.0f), caption + " depth"});
        cv::Mat validity;
        cv::cvtColor(c.validity(), validity, cv::COLOR_GRAY2RGB);
        tiles.push_back({validity, caption + " valid/filled"});
      }
      sum += c.timings;
      ++frames;
      return true;
    });
    const ConditioningTimings mean = sum / static_cast<double>(frames);
    conditioning.push_back({{"source", path},
                            {"frames", frames},
                            {"crop", toJson(*conditioner.crop())},
                            {"ms_per_frame", toJson(mean)}});
    if (!global.quiet) {
      std::cerr << "demo: conditioned " << frames << " frames of '" << path << "', " << mean.totalMs
                << " ms per frame\n";
    }
  }
  // Does mapping line depth edges up with colour edges? The NYU frame is not registered.
  {
    const RgbdFrame nyu = openSource((fs::path(data) / "rgbd/single/nyu").string())->read(0);
    const EdgeAlignment before = measureEdgeAlignment(nyu.depth, nyu.color);
    const EdgeAlignment after = measureEdgeAlignment(
        mapDepthToColor(nyu.depth, nyu.depthIntrinsics, nyu.colorIntrinsics, nyu.depthToColor)
            .depth,
        nyu.color);
    conditioning.push_back(
        {{"source", "rgbd/single/nyu"},
         {"edge_alignment_px",
          {{"unmapped", before.meanDistancePx}, {"mapped", after.meanDistancePx}}}});
    if (!global.quiet) {
      std::cerr << "demo: NYU depth-to-colour-edge distance " << before.meanDistancePx
                << " px unmapped, " << after.meanDistancePx << " px mapped\n";
    }
  }
  writeTextAtomic((fs::path(args.out) / "conditioning.json").string(), conditioning.dump(2) + "\n");

  const std::string sheet = (fs::path(args.out) / "contact_sheet.png").string();
  writeImageAtomic(sheet, makeContactSheet(tiles, 6, 256));
  const std::string json = (fs::path(args.out) / "sources.json").string();
  writeTextAtomic(json, report.dump(2) + "\n");
  std::cout << "wrote " << sheet << "\nwrote " << json << "\nwrote "
            << (fs::path(args.out) / "conditioning.json").string() << "\n";
}

}  // namespace

void addDemoCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* cmd = app.add_subcommand(
      "demo", "Run the pipeline on the data bundled in the repository (no arguments needed)");
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_option("--data", args->data, "Bundled data folder (default: the repository's data/)");
  cmd->callback([args, &global] { runDemo(*args, global); });
}

}  // namespace geomr::cli
