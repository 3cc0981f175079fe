// geomr normals-eval SOURCE --out DIR [--methods LIST] [--frames A:B] [--heatmap-every K]

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#include <opencv2/core.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/normals/normal_evaluation.hpp"
#include "geomr/sources/synthetic_source.hpp"
#include "progress.hpp"
#include "report_meta.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct NormalsEvalArgs {
  SourceArgs source;
  std::string out;
  std::string frames;
  std::string methods;
  std::string baselineInput = "conditioned";
  int heatmapEvery = 0;
  double maxDeg = 20.0;
  int detectEvery = 10;
  int normalRadius = NormalEstimationOptions{}.radius;
  int normalSmoothing = NormalEstimationOptions{}.smoothing;
  float exponent = NormalBlendingOptions{}.exponent;
  int snapNearEdges = NormalBlendingOptions{}.snapNearEdges;
};

json statsJson(const AngularErrorStats& s) {
  if (s.pixels == 0) {
    return {{"mean_deg", nullptr}, {"median_deg", nullptr},  {"rms_deg", nullptr},
            {"p95_deg", nullptr},  {"within_5deg", nullptr}, {"pixels", 0}};
  }
  return {{"mean_deg", s.meanDeg}, {"median_deg", s.medianDeg},   {"rms_deg", s.rmsDeg},
          {"p95_deg", s.p95Deg},   {"within_5deg", s.within5deg}, {"pixels", s.pixels}};
}

std::string csvNumber(const json& j) {
  if (j.is_null()) return "";
  std::ostringstream s;
  s << j.get<double>();
  return s.str();
}

std::string frameFile(const char* stem, const std::string& method, std::size_t index) {
  char name[128];
  std::snprintf(name, sizeof name, "%s_%s_%06zu.png", stem, method.c_str(), index);
  return name;
}

std::string fixed(const json& j, int digits, double scale = 1.0) {
  if (j.is_null()) return "&ndash;";
  char text[32];
  std::snprintf(text, sizeof text, "%.*f", digits, j.get<double>() * scale);
  return text;
}

/// The side-by-side page: a table of the statistics, then per method its histogram and heatmaps.
std::string indexHtml(const json& report, const std::vector<std::string>& methods,
                      const std::vector<std::size_t>& heatmapFrames) {
  std::ostringstream h;
  h << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>GeoMR normal evaluation</title>"
       "<style>body{font-family:sans-serif;margin:20px}table{border-collapse:collapse}"
       "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}"
       "td:first-child{text-align:left}.row{display:flex;gap:8px;flex-wrap:wrap;align-items:"
       "flex-start}img{max-width:420px}</style></head><body>\n";
  h << "<h1>Normal quality</h1>\n<p>Source: <code>" << report["source"].get<std::string>()
    << "</code>, " << report["frames"] << " frames; reference: "
    << (report["ground_truth"].get<bool>()
            ? "ground-truth normals (plane and structure pixels)"
            : "robust plane fits on the raw points of the detected planes (plane pixels only)")
    << "; temporal: "
    << (report["poses"].get<bool>() ? "pixels mapped by the poses" : "static camera assumed")
    << ". Conditioning (not included in ms/frame): "
    << fixed(report["conditioning_ms_per_frame"], 2) << " ms/frame.</p>\n";
  h << "<table><tr><th>method</th><th>category</th><th>mean&deg;</th><th>median&deg;</th>"
       "<th>RMS&deg;</th><th>p95&deg;</th><th>&lt;5&deg; %</th><th>pixels</th>"
       "<th>temporal&deg;</th><th>ms/frame</th></tr>\n";
  for (const std::string& m : methods) {
    const json& r = report["methods"][m];
    for (const char* category : {"plane", "structure"}) {
      if (r[category].is_null()) continue;
      const json& s = r[category];
      h << "<tr><td>" << m << "</td><td>" << category << "</td><td>" << fixed(s["mean_deg"], 2)
        << "</td><td>" << fixed(s["median_deg"], 2) << "</td><td>" << fixed(s["rms_deg"], 2)
        << "</td><td>" << fixed(s["p95_deg"], 2) << "</td><td>" << fixed(s["within_5deg"], 1, 100)
        << "</td><td>" << s["pixels"] << "</td><td>" << fixed(r["temporal_deg"], 3) << "</td><td>"
        << fixed(r["ms_per_frame"], 2) << "</td></tr>\n";
    }
  }
  h << "</table>\n";
  for (const std::string& m : methods) {
    h << "<h2>" << m << "</h2>\n<div class=\"row\"><img src=\"histogram_" << m << ".png\">";
    for (std::size_t i : heatmapFrames) {
      h << "<img src=\"" << frameFile("heatmap", m, i) << "\">";
    }
    h << "</div>\n";
  }
  h << "</body></html>\n";
  return h.str();
}

void runNormalsEval(const NormalsEvalArgs& args, const GlobalArgs& global) {
  NormalEvaluationOptions options;
  if (!args.methods.empty()) {
    options.methods.clear();
    std::stringstream list(args.methods);
    std::string name;
    while (std::getline(list, name, ',')) {
      const EvalMethod m = parseEvalMethod(name);
      if (std::find(options.methods.begin(), options.methods.end(), m) == options.methods.end()) {
        options.methods.push_back(m);
      }
    }
    if (options.methods.empty()) throw InputError("--methods names no method");
  }
  if (args.baselineInput != "conditioned" && args.baselineInput != "raw") {
    throw InputError("--baseline-input '" + args.baselineInput + "' (expected conditioned or raw)");
  }
  options.baselinesOnRawDepth = args.baselineInput == "raw";
  options.planes.detectEvery = args.detectEvery;
  options.blending.exponent = args.exponent;
  options.blending.snapNearEdges = args.snapNearEdges;
  options.normals.radius = args.normalRadius;
  options.normals.smoothing = args.normalSmoothing;
  // The options' own checks, behind the ranges of the flags (a usage error either way).
  validateFlags("--normal-radius, --normal-smoothing", [&] { options.normals.validate(); });
  validateFlags("--detect-every", [&] { options.planes.validate(); });
  validateFlags("--blend-exponent, --snap-edges", [&] { options.blending.validate(); });

  std::unique_ptr<FrameSource> source = args.source.open();
  if (!source->info().hasDepth) {
    throw InputError("source '" + args.source.spec + "' has no depth to evaluate");
  }
  ReadOptions read;
  read.skipBadFrames = args.source.skipBadFrames;
  if (!args.frames.empty()) parseFrameRange(args.frames, read);
  checkFrameRange(source->info(), read, args.source.spec);
  const std::optional<std::size_t> total = framesToRead(source->info(), read);
  // Heatmaps of about five frames unless asked otherwise.
  const std::size_t every = args.heatmapEvery > 0
                                ? static_cast<std::size_t>(args.heatmapEvery)
                                : std::max<std::size_t>(1, (total.value_or(50) + 4) / 5);
  const fs::path out(args.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw InputError("cannot create output folder '" + args.out + "': " + ec.message());

  NormalEvaluator evaluator(options);
  // Ground truth: from a synth:// source itself, or beside the frames of a `geomr synth` folder.
  const auto* synthetic = dynamic_cast<const SyntheticSource*>(source.get());
  const std::string location = source->info().location;
  const bool folder = !synthetic && fs::is_directory(location);
  std::vector<std::size_t> heatmapFrames;
  Progress progress("normals-eval", total, global.quiet);
  std::size_t done = 0;
  readFrames(
      *source, read,
      [&](const RgbdFrame& frame) {
        std::optional<SyntheticGroundTruth> truth;
        if (synthetic) truth = synthetic->groundTruth(frame.index);
        if (folder) truth = readSyntheticGroundTruth(location, frame.index);
        std::optional<NormalGroundTruth> gt;
        if (truth) gt = NormalGroundTruth{truth->normals, truth->planeLabels};
        const FrameNormalEvaluation e = evaluator.addFrame(frame, gt ? &*gt : nullptr);
        if (done % every == 0) {
          heatmapFrames.push_back(e.index);
          for (const auto& [method, error] : e.errorDeg) {
            const std::string name = methodName(method);
            writeImageAtomic((out / frameFile("heatmap", name, e.index)).string(),
                             renderErrorHeatmap(error, e.color, args.maxDeg,
                                                name + ", frame " + std::to_string(e.index)));
          }
        }
        progress.update(++done);
        return true;
      },
      [&](const FrameError& e) {
        if (!global.quiet) std::cerr << "warning: skipped " << e.what() << "\n";
      });
  progress.finish();
  if (evaluator.frames() == 0)
    throw InputError("no frame of '" + args.source.spec + "' was evaluated");

  json report;
  report["source"] = args.source.spec;
  report["frames"] = evaluator.frames();
  report["ground_truth"] = evaluator.hasGroundTruth();
  report["poses"] = evaluator.hasPoses();
  report["conditioning_ms_per_frame"] = evaluator.conditioningMsPerFrame();
  report["methods"] = json::object();
  std::vector<std::string> names;
  std::ostringstream csv;
  csv << "method,category,mean_deg,median_deg,rms_deg,p95_deg,within_5deg,pixels,temporal_deg,"
         "ms_per_frame\n";
  std::size_t planePixels = 0;
  for (EvalMethod m : options.methods) {
    const MethodEvaluation& r = evaluator.results().at(m);
    const std::string name = methodName(m);
    names.push_back(name);
    json j;
    j["plane"] = statsJson(r.plane.stats());
    j["structure"] = evaluator.hasGroundTruth() ? statsJson(r.structure.stats()) : json(nullptr);
    j["temporal_deg"] = r.temporalPixels > 0
                            ? json(r.temporalSumDeg / static_cast<double>(r.temporalPixels))
                            : json(nullptr);
    j["ms_per_frame"] = r.totalMs / static_cast<double>(evaluator.frames());
    planePixels = std::max(planePixels, r.plane.stats().pixels);
    for (const char* category : {"plane", "structure"}) {
      if (j[category].is_null()) continue;
      const json& s = j[category];
      csv << name << "," << category << "," << csvNumber(s["mean_deg"]) << ","
          << csvNumber(s["median_deg"]) << "," << csvNumber(s["rms_deg"]) << ","
          << csvNumber(s["p95_deg"]) << "," << csvNumber(s["within_5deg"]) << "," << s["pixels"]
          << "," << csvNumber(j["temporal_deg"]) << "," << csvNumber(j["ms_per_frame"]) << "\n";
    }
    report["methods"][name] = j;
    writeImageAtomic((out / ("histogram_" + name + ".png")).string(),
                     renderErrorHistogram(
                         r.plane, evaluator.hasGroundTruth() ? &r.structure : nullptr, 30, name));
  }
  addReportMeta(report);
  writeTextAtomic((out / "report.json").string(), report.dump(2) + "\n");
  writeTextAtomic((out / "report.csv").string(), csv.str());
  writeTextAtomic((out / "index.html").string(), indexHtml(report, names, heatmapFrames));
  if (!global.quiet) {
    if (planePixels == 0) {
      std::cerr << "warning: no plane pixels were found in any frame; the plane statistics are "
                   "empty (null in report.json)\n";
    }
    std::cerr << "normals-eval: " << evaluator.frames() << " frames; plane mean error:";
    for (EvalMethod m : options.methods) {
      const AngularErrorStats s = evaluator.results().at(m).plane.stats();
      char text[64];
      std::snprintf(text, sizeof text, " %s %.2f", methodName(m), s.meanDeg);
      std::cerr << text;
    }
    std::cerr << " deg; report in " << (out / "index.html").string() << "\n";
  }
}

}  // namespace

void addNormalsEvalCommand(CLI::App& app, const GlobalArgs& global) {
  auto args = std::make_shared<NormalsEvalArgs>();
  std::string names;
  for (EvalMethod m : allEvalMethods())
    names += std::string(names.empty() ? "" : ",") + methodName(m);
  CLI::App* cmd = app.add_subcommand(
      "normals-eval",
      "Compare normal estimation methods against plane normals (real data: robust fits on the "
      "raw points of detected planes) or the ground truth of synth:// sources and `geomr synth` "
      "folders (plane and structure pixels); write report.json, report.csv, "
      "heatmap_<method>_<frame>.png, histogram_<method>.png and index.html");
  args->source.addTo(*cmd);
  cmd->add_option("--out", args->out, "Output folder")->required();
  cmd->add_option("--methods", args->methods, "Comma-separated methods (default: all): " + names);
  cmd->add_option("--frames", args->frames, "Half-open 0-based frame range A:B (default: all)");
  cmd->add_option("--baseline-input", args->baselineInput,
                  "Depth the PCL/OpenCV baselines run on: conditioned (as gif) or raw")
      ->capture_default_str();
  cmd->add_option("--heatmap-every", args->heatmapEvery,
                  "Write heatmaps every K frames (default: about five frames)")
      ->check(CLI::Range(0, 1000000));
  cmd->add_option("--max-deg", args->maxDeg, "Top of the heatmap colour scale (degrees)")
      ->capture_default_str()
      ->check(inRange(0.1, 180.0, "degrees"));
  cmd->add_option("--detect-every", args->detectEvery,
                  "Full plane detection every N frames, tracking in between")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--normal-radius", args->normalRadius,
                  "Step in pixels of the central differences of raw, gif and blended")
      ->capture_default_str()
      ->check(CLI::Range(1, 15));
  cmd->add_option("--normal-smoothing", args->normalSmoothing,
                  "Box half-size in pixels over which points are averaged before differencing")
      ->capture_default_str()
      ->check(CLI::Range(0, 15));
  cmd->add_option("--blend-exponent", args->exponent,
                  "Exponent of the angle-weighted blending weight dot(n, n_plane)^k, > 0")
      ->capture_default_str();
  cmd->add_option("--snap-edges", args->snapNearEdges,
                  "Plane pixels within this many pixels of a depth edge take the plane normal "
                  "(-1: the normals' support; 0: off)")
      ->capture_default_str()
      ->check(CLI::Range(-1, 64));
  cmd->callback([args, &global] { runNormalsEval(*args, global); });
}

}  // namespace geomr::cli
