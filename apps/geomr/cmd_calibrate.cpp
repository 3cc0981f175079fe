// geomr calibrate SOURCE --out calibration.json [--frames A:B]

#include <iostream>
#include <memory>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/conditioning/edge_calibration.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "output_paths.hpp"
#include "progress.hpp"
#include "report_meta.hpp"

namespace geomr::cli {

namespace {
using nlohmann::json;

struct CalibrateArgs {
  SourceArgs source;
  std::string out;
  std::string frames;
};

/// {width, height, fx, fy, cx, cy, distortion: [k1, k2, p1, p2, k3]}
json intrinsicsJson(const CameraIntrinsics& k) {
  json j = toJson(k);
  j["distortion"] = k.distortion;
  return j;
}

/// The file `geomr calibrate` writes (README, "geomr calibrate").
json calibrationJson(const EdgeCalibration& c) {
  const Eigen::Matrix4d m = c.depthToColor.matrix();
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  const EdgeCalibrationStats& s = c.stats;
  return {{"depth_intrinsics", intrinsicsJson(c.depthIntrinsics)},
          {"color_intrinsics", intrinsicsJson(c.colorIntrinsics)},
          {"depth_to_color", rows},
          {"alignment_px", {{"before", c.alignmentBeforePx}, {"after", c.alignmentAfterPx}}},
          {"frames", s.frames},
          {"stats",
           {{"contour_points", s.contourPoints},
            {"focal_scale", s.focalScale},
            {"roll_rad", s.rollRadians},
            {"grid_evaluations", s.gridEvaluations},
            {"solver_starts", s.solverStarts},
            {"solver_iterations", s.solverIterations},
            {"converged", s.converged},
            {"cost_before_solver", s.initialCost},
            {"cost_after_solver", s.finalCost}}}};
}

void runCalibrate(const CalibrateArgs& args, const GlobalArgs& global) {
  checkOutputFile("--out", args.out);  // before minutes of calibration
  std::unique_ptr<FrameSource> source = args.source.open();
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);
  if (!source->info().hasDepth) {
    throw InputError("source '" + args.source.spec + "' has no depth to calibrate");
  }
  EdgeCalibrator calibrator;
  Progress progress("calibrate", framesToRead(source->info(), read), global.quiet);
  std::size_t done = 0;
  readFrames(
      *source, read,
      [&](const RgbdFrame& frame) {
        calibrator.addFrame(frame);
        progress.update(++done);
        return true;
      },
      [&](const FrameError& e) {
        if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
      });
  progress.finish();
  EdgeCalibration calibration;
  try {
    calibration = calibrator.calibrate();
  } catch (const InputError& e) {
    throw InputError("source '" + args.source.spec + "': " + e.what());
  }
  json report = calibrationJson(calibration);
  addReportMeta(report);
  writeTextAtomic(args.out, report.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "calibrate: " << calibration.stats.frames
              << " frames, contour-to-colour-edge distance " << calibration.alignmentBeforePx
              << " px before, " << calibration.alignmentAfterPx << " px after; depth focal x"
              << calibration.stats.focalScale << ", wrote '" << args.out << "'\n";
  }
}

}  // namespace

void addCalibrateCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate",
      "Estimate the depth camera's intrinsics relative to colour and the depth-to-colour transform "
      "from the frames, by aligning occluding depth contours with colour edges; write JSON "
      "{depth_intrinsics, color_intrinsics, depth_to_color (4x4 row-major), alignment_px {before, "
      "after}, frames}");
  args->source.addTo(*cmd);
  cmd->add_option("--out", args->out, "Output calibration JSON file")->required();
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->callback([args, &global] { runCalibrate(*args, global); });
}

}  // namespace geomr::cli
