// geomr ibl dfg --size N --out FILE.exr
// geomr ibl prefilter PANORAMA --out DIR [--format faces|panorama] (like Filament's cmgen)

#include <filesystem>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "geomr/core/error.hpp"
#include "geomr/core/image_io.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/environment/evaluation.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"
#include "geomr/lighting/gl_ibl.hpp"
#include "geomr/lighting/ibl.hpp"
#include "report_meta.hpp"
#include "usage.hpp"

namespace geomr::cli {

namespace {
namespace fs = std::filesystem;

struct DfgArgs {
  int size = 128;
  int samples = 1024;
  std::string out;
};

struct PrefilterArgs {
  std::string panorama;
  std::string out;
  std::string format = "faces";
  int size = 256;
  int levels = 7;
  int samples = 32;
  int irradianceSize = 128;
  std::string diffuse = "sh2";
  int diffuseSamples = 32;
  std::string backend = "cpu";
};

const char* kFaceNames[6] = {"px", "nx", "py", "ny", "pz", "nz"};

// Ranges of the numeric options: values outside are usage errors (exit 2) before any work. They
// bound one run to a few GiB (a 2048 px cube map of RGB floats is 288 MiB; its panorama 384 MiB)
// and to minutes of CPU at the largest values.
constexpr int kMaxDfgSize = 512;          ///< DFG table texels per side
constexpr int kMaxDfgSamples = 16384;     ///< DFG samples per texel
constexpr int kMaxSpecularSize = 2048;    ///< specular mip 0 face texels (a power of two)
constexpr int kMaxLevels = 12;            ///< log2(kMaxSpecularSize) + 1 mips, down to 1 texel
constexpr int kMaxSamples = 1024;         ///< GGX samples per texel
constexpr int kMaxIrradianceSize = 512;   ///< diffuse probe face texels
constexpr int kMaxDiffuseSamples = 1024;  ///< cosine samples per texel

/// prefilter --size: a power of two from 2 to kMaxSpecularSize.
const CLI::Validator kSpecularSize(
    [](std::string& text) -> std::string {
      int value = 0;
      if (CLI::detail::lexical_cast(text, value) && value >= 2 && value <= kMaxSpecularSize &&
          (value & (value - 1)) == 0) {
        return {};
      }
      return "face size '" + text + "' (expected a power of two, 2 to " +
             std::to_string(kMaxSpecularSize) + ")";
    },
    "power of two in [2 - " + std::to_string(kMaxSpecularSize) + "]");

void requireExr(const std::string& path) {
  if (fs::path(path).extension() != ".exr") {
    throw InputError("output '" + path + "': expected a .exr file name");
  }
}

void runDfg(const DfgArgs& a, const GlobalArgs& global) {
  requireExr(a.out);
  const Stopwatch stopwatch;
  const cv::Mat dfg = computeDfg(a.size, a.samples);
  const double ms = stopwatch.elapsedMs();
  // writeImageAtomic converts RGB to OpenCV's BGR: the file's R, G, B hold A, B, diffuse.
  writeImageAtomic(a.out, dfg, true);
  if (!global.quiet) std::cerr << "ibl dfg: " << a.size << " x " << a.size << ", " << ms << " ms\n";
}

/// Writes one cube map as six faces or one panorama (4 x face wide), EXR, R G B in file order.
void writeCube(const fs::path& dir, const std::string& stem, const Cubemap& cube, bool faces) {
  if (faces) {
    for (int f = 0; f < 6; ++f) {
      writeImageAtomic((dir / (stem + "_" + kFaceNames[f] + ".exr")).string(), cube.faces[f], true);
    }
  } else {
    writeImageAtomic((dir / (stem + ".exr")).string(), cubemapToEquirect(cube, 4 * cube.size()),
                     true);
  }
}

void runPrefilter(const PrefilterArgs& a, const GlobalArgs& global) {
  PrefilterOptions o;
  o.specular.size = a.size;
  o.specular.levels = a.levels;
  o.specular.samples = a.samples;
  o.irradianceSize = a.irradianceSize;
  o.dfgSize = 0;
  // Each option is in range (its check); --levels must also fit --size.
  validateFlags("--levels, --size", [&] { o.specular.validate(); });
  const cv::Mat pano = readPanoramaFile(a.panorama, global.quiet);
  const fs::path out(a.out);
  fs::create_directories(out);
  Stopwatch stopwatch;
  // The environment at the specular base size (or finer), supersampled when the panorama is finer.
  const int envSize = a.size;
  const int supersample = std::max(1, pano.rows / envSize);
  const Cubemap env = equirectToCubemap(pano, envSize, std::min(supersample, 4));
  const double convertMs = stopwatch.lapMs();
  std::unique_ptr<GlContext> context;
  std::unique_ptr<GlPrefilter> gl;
  if (a.backend == "gl") {
    try {
      context = std::make_unique<GlContext>();
    } catch (const EnvironmentError& e) {
      throw EnvironmentError(std::string("--backend gl: ") + e.what() +
                             "; use --backend cpu (the default) on this machine");
    }
    gl = std::make_unique<GlPrefilter>(*context);
  }
  stopwatch.restart();
  const std::vector<Cubemap> specular =
      gl ? gl->prefilterSpecular(env, o.specular) : prefilterSpecular(env, o.specular);
  const double specularMs = stopwatch.lapMs();
  const SphericalHarmonics sh = projectSphericalHarmonics(env);
  Cubemap irradiance;
  if (a.diffuse == "sh2") {
    irradiance = irradianceCubemap(sh, o.irradianceSize);
  } else {
    irradiance =
        gl ? gl->irradianceImportanceSampled(env, o.irradianceSize, a.diffuseSamples)
           : irradianceImportanceSampled(buildMipChain(env), o.irradianceSize, a.diffuseSamples);
  }
  const double diffuseMs = stopwatch.lapMs();

  const bool faces = a.format == "faces";
  nlohmann::json j;
  j["panorama"] = a.panorama;
  j["format"] = a.format;
  j["specular"] = nlohmann::json::array();
  for (std::size_t i = 0; i < specular.size(); ++i) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "specular_m%zu", i);
    writeCube(out, stem, specular[i], faces);
    j["specular"].push_back(
        {{"mip", i},
         {"size", specular[i].size()},
         {"perceptual_roughness", static_cast<double>(i) / (specular.size() - 1)},
         {"file", std::string(stem) + (faces ? "_{px,nx,py,ny,pz,nz}.exr" : ".exr")}});
  }
  writeCube(out, "irradiance", irradiance, faces);
  j["irradiance"] = {{"size", irradiance.size()}, {"method", a.diffuse}, {"stores", "E(n)/pi"}};
  nlohmann::json coeffs = nlohmann::json::array();
  for (const cv::Vec3f& c : sh.coefficients) coeffs.push_back({c[0], c[1], c[2]});
  j["sh_radiance_coefficients"] = coeffs;
  j["timings_ms"] = {
      {"equirect_to_cube", convertMs}, {"specular", specularMs}, {"diffuse", diffuseMs}};
  j["samples"] = a.samples;
  j["backend"] = a.backend;
  if (context) j["gl_renderer"] = context->renderer();

  // A picture to look at: every mip and the irradiance as panoramas, one exposure.
  const CameraResponse display = CameraResponse::reinhard(autoExposure(pano));
  const int w = 512;
  std::vector<cv::Mat> rows;
  for (const Cubemap& c : specular) {
    rows.push_back(radianceToSrgb8(cubemapToEquirect(c, w), display));
  }
  rows.push_back(radianceToSrgb8(cubemapToEquirect(irradiance, w), display));
  cv::Mat preview;
  cv::vconcat(rows, preview);
  writeImageAtomic((out / "preview.png").string(), preview);
  addReportMeta(j);
  writeTextAtomic((out / "probe.json").string(), j.dump(2) + "\n");
  if (!global.quiet) {
    std::cerr << "ibl prefilter: " << specular.size() << " specular mips (" << specularMs
              << " ms), " << a.diffuse << " diffuse (" << diffuseMs << " ms)\n";
  }
}

}  // namespace

void addIblCommand(CLI::App& app, const GlobalArgs& global) {
  CLI::App* ibl = app.add_subcommand("ibl", "Image-based lighting tables and probes as files");
  ibl->require_subcommand(1);

  auto dfg = std::make_shared<DfgArgs>();
  CLI::App* d = ibl->add_subcommand(
      "dfg",
      "Split-sum DFG table: texel (i, j) for n.v = (i + 0.5)/N, roughness = (j + 0.5)/N; "
      "EXR R = A, G = B (E = f0 A + B), B = Burley diffuse albedo");
  d->add_option("--size", dfg->size,
                "Table size N, 1 to " + std::to_string(kMaxDfgSize) + " (default 128)")
      ->check(CLI::Range(1, kMaxDfgSize));
  d->add_option("--samples", dfg->samples,
                "Samples per texel, 1 to " + std::to_string(kMaxDfgSamples) + " (default 1024)")
      ->check(CLI::Range(1, kMaxDfgSamples));
  d->add_option("--out", dfg->out, "Output .exr")->required();
  d->callback([dfg, &global] { runDfg(*dfg, global); });

  auto pre = std::make_shared<PrefilterArgs>();
  CLI::App* p =
      ibl->add_subcommand("prefilter",
                          "GGX specular mips and the diffuse probe of an equirectangular panorama: "
                          "specular_mI*.exr, irradiance*.exr, probe.json, preview.png");
  p->add_option("PANORAMA", pre->panorama, "Equirectangular .hdr or .exr (linear)")->required();
  p->add_option("--out", pre->out, "Output folder")->required();
  p->add_option("--format", pre->format, "faces (six EXR per cube map) or panorama (one EXR)")
      ->check(CLI::IsMember({"faces", "panorama"}));
  p->add_option("--size", pre->size,
                "Specular mip 0 face size, a power of two, 2 to " +
                    std::to_string(kMaxSpecularSize) + " (default 256)")
      ->check(kSpecularSize);
  p->add_option("--levels", pre->levels,
                "Specular mips, 2 to log2(--size) + 1 (at most " + std::to_string(kMaxLevels) +
                    "); mip i = roughness i/(levels-1) (default 7)")
      ->check(CLI::Range(2, kMaxLevels));
  p->add_option("--samples", pre->samples,
                "GGX samples per texel, 1 to " + std::to_string(kMaxSamples) + " (default 32)")
      ->check(CLI::Range(1, kMaxSamples));
  p->add_option("--irradiance-size", pre->irradianceSize,
                "Diffuse face size, 1 to " + std::to_string(kMaxIrradianceSize) + " (default 128)")
      ->check(CLI::Range(1, kMaxIrradianceSize));
  p->add_option("--diffuse", pre->diffuse, "sh2 (default) or sampled (cosine importance sampling)")
      ->check(CLI::IsMember({"sh2", "sampled"}));
  p->add_option("--diffuse-samples", pre->diffuseSamples,
                "Samples per texel for --diffuse sampled, 1 to " +
                    std::to_string(kMaxDiffuseSamples) + " (default 32)")
      ->check(CLI::Range(1, kMaxDiffuseSamples));
  p->add_option("--backend", pre->backend,
                "cpu (default) | gl: the GGX mips (and --diffuse sampled) on OpenGL 4.5 through "
                "headless EGL; SH2 stays on the CPU")
      ->check(CLI::IsMember({"cpu", "gl"}));
  p->callback([pre, &global] { runPrefilter(*pre, global); });
}

}  // namespace geomr::cli
