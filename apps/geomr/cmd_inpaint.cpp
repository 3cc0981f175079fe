// geomr inpaint PANORAMA --mask MASK --out FILE [--method nn|pullpush] [--model FILE]

#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/environment/inpainting.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;

enum class InpaintMethod {
  Network,   ///< pull-push plus the trained network's correction of it (Inpainter)
  PullPush,  ///< the non-learned baseline (completePullPush)
};

struct InpaintArgs {
  std::string panorama;
  std::string mask;
  std::string out;
  InpaintMethod method = InpaintMethod::Network;
  std::string model;
};

cv::Mat readMask(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError("mask '" + path + "' does not exist or is not a file");
  }
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {  // a header above OpenCV's size limits, a decoder's error
    throw InputError("mask '" + path + "' cannot be decoded (OpenCV: " + e.err + ")");
  }
  if (m.empty()) throw InputError("mask '" + path + "' cannot be read as an image");
  return m;
}

std::string defaultModel() {
  return (fs::path(bundledDataDir()) / "models/inpainting.onnx").string();
}

void runInpaint(const InpaintArgs& args, const GlobalArgs& global) {
  const cv::Mat panorama = readPanoramaFile(args.panorama, global.quiet);
  const cv::Mat mask = readMask(args.mask);
  if (mask.size() != panorama.size()) {
    throw InputError("mask '" + args.mask + "' is " + std::to_string(mask.cols) + "x" +
                     std::to_string(mask.rows) + " but panorama '" + args.panorama + "' is " +
                     std::to_string(panorama.cols) + "x" + std::to_string(panorama.rows));
  }
  if (panorama.rows < 4) {
    throw InputError("panorama '" + args.panorama + "' is " + std::to_string(panorama.cols) + "x" +
                     std::to_string(panorama.rows) + "; inpainting needs at least 8x4");
  }
  if (args.method == InpaintMethod::PullPush && cv::countNonZero(mask) == 0) {
    throw InputError("mask '" + args.mask + "' marks no pixel as known; pull-push needs one");
  }
  const Stopwatch stopwatch;
  cv::Mat result;
  if (args.method == InpaintMethod::PullPush) {
    result = completePullPush(panorama, mask);
  } else {
    Inpainter inpainter(args.model.empty() ? defaultModel() : args.model);
    result = inpainter.complete(panorama, mask);
  }
  const double ms = stopwatch.elapsedMs();
  if (const fs::path parent = fs::path(args.out).parent_path(); !parent.empty()) {
    fs::create_directories(parent);
  }
  writePanorama(args.out, result);
  if (!global.quiet) {
    const double holes = 100.0 * (1.0 - cv::countNonZero(mask) / static_cast<double>(mask.total()));
    std::cerr << "inpaint: " << (args.method == InpaintMethod::PullPush ? "pull-push" : "network")
              << ", " << panorama.cols << "x" << panorama.rows << ", " << holes << " % holes, "
              << ms << " ms -> " << args.out << "\n";
  }
}

}  // namespace

void addInpaintCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<InpaintArgs>();
  CLI::App* cmd = app.add_subcommand(
      "inpaint",
      "Complete an equirectangular HDR panorama where MASK is 0 (docs/design.md section 9.4): "
      "known pixels are kept, "
      "holes filled by pull-push plus the trained network's correction (nn) or by pull-push alone. "
      "PANORAMA and an .hdr/.exr FILE "
      "are linear; a .png/.jpg FILE is tone-mapped for display");
  cmd->add_option("PANORAMA", args->panorama, "Panorama (.hdr, .exr; W = 2H), linear RGB")
      ->required();
  cmd->add_option("--mask", args->mask, "8-bit mask of the panorama's size, 255 = known, 0 = hole")
      ->required();
  cmd->add_option("--out", args->out, "Output panorama (.hdr, .exr, .png, .jpg)")->required();
  const std::map<std::string, InpaintMethod> methods{{"nn", InpaintMethod::Network},
                                                     {"pullpush", InpaintMethod::PullPush}};
  cmd->add_option("--method", args->method, "nn (default) or pullpush")
      ->transform(CLI::CheckedTransformer(methods, CLI::ignore_case));
  cmd->add_option("--model", args->model,
                  "ONNX model (default: the bundled data/models/inpainting.onnx)");
  cmd->callback([args, &global] { runInpaint(*args, global); });
}

}  // namespace geomr::cli
