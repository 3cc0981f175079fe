// ltc_fit: fits the linearly transformed cosine table of GeoMR's GGX lobe
// (lighting/src/ltc_table.inc; docs/design.md section 7), after Heitz, Dupuy, Hill and Neubelt
// 2016 and their fitting code (fitLTC.cpp).
//
//   build/tools/ltc_fit [--samples S] [--threads T] --output lighting/src/ltc_table.inc
//   build/tools/ltc_fit --check [--check-samples S]
//
// For each node of the ltc::kTableSize^2 grid (perceptual roughness r = i / (N - 1), alpha =
// max(r, 0.045)^2 as the renderer; view at sqrt(1 - cos theta_v) = j / (N - 1), cos theta_v at
// least kMinCosTheta) the target is f n.l of lighting/brdf.hpp with F = 1 (brdf::evaluateCos,
// albedo 0, f0 = 1). The LTC is M = R [[a, 0, b], [0, c, 0], [d, 0, 1]], R turning z onto the
// lobe's mean direction; a, b, c, d minimise the L3 error int |f n.l - norm D_ltc|^3 dw, estimated
// with S x S stratified samples of each distribution combined by the balance heuristic, by
// Nelder-Mead starting from the neighbouring node (normal view: one parameter, a = c, b = d = 0).
// norm = int f n.l dw and fresnel = int f n.l (1 - v.h)^5 dw come from GGX importance sampling.
//
// --check evaluates the table compiled into geomr::lighting per node against an independent
// Monte Carlo integration: the L1 distance int |f n.l - norm D_ltc| dw / norm (an upper bound of
// the relative error of any light's specular integral) and the table's norm against a fresh
// estimate. One CSV line per node, then a summary.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Dense>

#include "geomr/lighting/brdf.hpp"
#include "geomr/lighting/ltc.hpp"

namespace {

constexpr int kN = geomr::ltc::kTableSize;
constexpr double kMinCosTheta = 1e-3;

struct Options {
  std::string output;
  int samples = 32;        // per axis, per distribution, of the fit's error estimate
  int checkSamples = 256;  // per axis, per distribution, of --check
  int threads = 2;
  bool check = false;
};

/// View and roughness of node (row, column).
struct Node {
  double perceptualRoughness;
  double alpha;
  Eigen::Vector3d v;
};

Node node(int row, int column) {
  const double r = static_cast<double>(row) / (kN - 1);
  const double s = static_cast<double>(column) / (kN - 1);
  const double cosTheta = std::max(1.0 - s * s, kMinCosTheta);
  const double a = std::max(r, static_cast<double>(geomr::brdf::kMinPerceptualRoughness));
  return {r, a * a, Eigen::Vector3d(std::sqrt(1.0 - cosTheta * cosTheta), 0.0, cosTheta)};
}

/// GeoMR's GGX f n.l (normal +z) with f0 = 1 (F = 1) or f0 = 0 (F = (1 - v.h)^5), and the pdf of
/// GGX half-vector sampling, pdf(l) = D n.h / (4 v.h).
struct GgxTarget {
  Node at;

  double eval(const Eigen::Vector3d& l, double f0, double& pdf) const {
    pdf = 0.0;
    if (l.z() <= 0.0) return 0.0;
    const Eigen::Vector3d h = (at.v + l).normalized();
    const double VoH = at.v.dot(h);
    if (VoH <= 0.0) return 0.0;
    pdf = geomr::brdf::distributionGgx(static_cast<float>(h.z()), static_cast<float>(at.alpha)) *
          h.z() / (4.0 * VoH);
    const Eigen::Vector3f value = geomr::brdf::evaluateCos(
        Eigen::Vector3f::UnitZ(), at.v.cast<float>(), l.cast<float>(),
        static_cast<float>(at.perceptualRoughness), Eigen::Vector3f::Zero(),
        Eigen::Vector3f::Constant(static_cast<float>(f0)), geomr::brdf::DiffuseModel::Lambert);
    return value.x();
  }

  /// A light direction from the half vector sampled with pdf D n.h (Walter et al. 2007).
  Eigen::Vector3d sample(double u1, double u2) const {
    const double a2 = at.alpha * at.alpha;
    const double cosT = std::sqrt((1.0 - u1) / (1.0 + (a2 - 1.0) * u1));
    const double sinT = std::sqrt(std::max(0.0, 1.0 - cosT * cosT));
    const double phi = 2.0 * M_PI * u2;
    const Eigen::Vector3d h(sinT * std::cos(phi), sinT * std::sin(phi), cosT);
    return 2.0 * at.v.dot(h) * h - at.v;
  }
};

/// A linearly transformed clamped cosine: D(w) = D_o(M^-1 w / |M^-1 w|) |det M^-1| / |M^-1 w|^3.
struct Lobe {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d inverse = Eigen::Matrix3d::Identity();
  double inverseDet = 1.0;

  explicit Lobe(const Eigen::Matrix3d& matrix)
      : m(matrix), inverse(matrix.inverse()), inverseDet(std::abs(inverse.determinant())) {}

  double eval(const Eigen::Vector3d& l) const {
    const Eigen::Vector3d o = inverse * l;
    const double len = o.norm();
    const double cosine = std::max(o.z() / len, 0.0) / M_PI;
    return cosine * inverseDet / (len * len * len);
  }
  Eigen::Vector3d sample(double u1, double u2) const {
    const double r = std::sqrt(u1), phi = 2.0 * M_PI * u2;
    const Eigen::Vector3d o(r * std::cos(phi), r * std::sin(phi), std::sqrt(1.0 - u1));
    return (m * o).normalized();
  }
};

/// Stratified points of an n x n grid, jittered by `rng` when given, else cell centres.
template <typename F>
void forEachSample(int n, std::mt19937* rng, F&& f) {
  std::uniform_real_distribution<double> jitter(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double du = rng ? jitter(*rng) : 0.5, dv = rng ? jitter(*rng) : 0.5;
      f((i + du) / n, (j + dv) / n);
    }
  }
}

/// norm, fresnel and the mean light direction of the target by GGX importance sampling.
struct Moments {
  double norm = 0.0, fresnel = 0.0;
  Eigen::Vector3d meanDirection = Eigen::Vector3d::UnitZ();
};

Moments moments(const GgxTarget& target, int n, std::mt19937* rng) {
  Moments out;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  forEachSample(n, rng, [&](double u1, double u2) {
    const Eigen::Vector3d l = target.sample(u1, u2);
    double pdf;
    const double one = target.eval(l, 1.0, pdf);
    if (pdf <= 0.0) return;
    double ignored;
    out.norm += one / pdf;
    out.fresnel += target.eval(l, 0.0, ignored) / pdf;
    mean += one / pdf * l;
  });
  const double count = static_cast<double>(n) * n;
  out.norm /= count;
  out.fresnel /= count;
  mean.y() = 0.0;  // the lobe is symmetric about the plane of v and n
  if (mean.norm() > 1e-12) out.meanDirection = mean.normalized();
  return out;
}

/// int |target - norm D_ltc|^p dw with both distributions sampled, balance heuristic.
double distance(const GgxTarget& target, const Lobe& lobe, double norm, int n, double power,
                std::mt19937* rng) {
  double sum = 0.0;
  auto add = [&](const Eigen::Vector3d& l) {
    double pdfBrdf;
    const double f = target.eval(l, 1.0, pdfBrdf);
    const double d = lobe.eval(l);
    const double pdfSum = pdfBrdf + d;
    if (pdfSum > 0.0) sum += std::pow(std::abs(f - norm * d), power) / pdfSum;
  };
  forEachSample(n, rng, [&](double u1, double u2) { add(lobe.sample(u1, u2)); });
  forEachSample(n, rng, [&](double u1, double u2) { add(target.sample(u1, u2)); });
  return sum / (static_cast<double>(n) * n);
}

/// Downhill simplex (Nelder and Mead 1965) with the standard coefficients.
Eigen::VectorXd nelderMead(const std::function<double(const Eigen::VectorXd&)>& f,
                           const Eigen::VectorXd& start, double step, double tolerance,
                           int maxIterations) {
  const int d = static_cast<int>(start.size());
  std::vector<Eigen::VectorXd> x(d + 1, start);
  std::vector<double> fx(d + 1);
  for (int i = 0; i < d; ++i) x[i + 1][i] += step;
  for (int i = 0; i <= d; ++i) fx[i] = f(x[i]);
  for (int it = 0; it < maxIterations; ++it) {
    std::vector<int> order(d + 1);
    for (int i = 0; i <= d; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return fx[a] < fx[b]; });
    const int best = order[0], worst = order[d], second = order[d - 1];
    if (std::abs(fx[worst] - fx[best]) <= tolerance * (std::abs(fx[best]) + 1e-30)) break;
    Eigen::VectorXd centroid = Eigen::VectorXd::Zero(d);
    for (int i = 0; i < d; ++i) centroid += x[order[i]] / d;
    const Eigen::VectorXd reflected = centroid + (centroid - x[worst]);
    const double fr = f(reflected);
    if (fr < fx[best]) {
      const Eigen::VectorXd expanded = centroid + 2.0 * (centroid - x[worst]);
      const double fe = f(expanded);
      x[worst] = fe < fr ? expanded : reflected;
      fx[worst] = std::min(fe, fr);
    } else if (fr < fx[second]) {
      x[worst] = reflected;
      fx[worst] = fr;
    } else {
      const bool outside = fr < fx[worst];
      const Eigen::VectorXd contracted =
          outside ? Eigen::VectorXd(centroid + 0.5 * (reflected - centroid))
                  : Eigen::VectorXd(centroid + 0.5 * (x[worst] - centroid));
      const double fc = f(contracted);
      if (fc < std::min(fr, fx[worst])) {
        x[worst] = contracted;
        fx[worst] = fc;
      } else {  // shrink towards the best point
        for (int i = 0; i <= d; ++i) {
          if (i == best) continue;
          x[i] = x[best] + 0.5 * (x[i] - x[best]);
          fx[i] = f(x[i]);
        }
      }
    }
  }
  return x[std::min_element(fx.begin(), fx.end()) - fx.begin()];
}

/// Fit parameters (a, b, c, d) of M = R [[a, 0, b], [0, c, 0], [d, 0, 1]].
using Params = Eigen::Vector4d;

Eigen::Matrix3d ltcMatrix(const Params& p, const Eigen::Vector3d& meanDirection) {
  Eigen::Matrix3d rotation;  // columns: tangent in the v-n plane, y, mean direction
  const Eigen::Vector3d& z = meanDirection;
  rotation.col(0) = Eigen::Vector3d(z.z(), 0.0, -z.x());
  rotation.col(1) = Eigen::Vector3d::UnitY();
  rotation.col(2) = z;
  Eigen::Matrix3d shape;
  shape << std::max(p[0], 1e-7), 0.0, p[1], 0.0, std::max(p[2], 1e-7), 0.0, p[3], 0.0, 1.0;
  return rotation * shape;
}

struct Fit {
  Params params = Params(1.0, 0.0, 1.0, 0.0);
  Eigen::Matrix3d inverse = Eigen::Matrix3d::Identity();  // normalised, (1, 1) = 1
  Moments moments;
};

Fit fitNode(int row, int column, const Params& start, const Options& o) {
  const GgxTarget target{node(row, column)};
  Fit fit;
  fit.moments = moments(target, 4 * o.samples, nullptr);
  const bool isotropic = column == 0;
  const Eigen::Vector3d mean = isotropic ? Eigen::Vector3d::UnitZ() : fit.moments.meanDirection;
  auto expand = [&](const Eigen::VectorXd& x) {
    return isotropic ? Params(x[0], 0.0, x[0], 0.0) : Params(x);
  };
  auto error = [&](const Eigen::VectorXd& x) {
    return distance(target, Lobe(ltcMatrix(expand(x), mean)), fit.moments.norm, o.samples, 3.0,
                    nullptr);
  };
  const Eigen::VectorXd x0 =
      isotropic ? Eigen::VectorXd::Constant(1, start[0]) : Eigen::VectorXd(start);
  fit.params = expand(nelderMead(error, x0, 0.05, 1e-5, 100 * static_cast<int>(x0.size())));
  const Eigen::Matrix3d inverse = ltcMatrix(fit.params, mean).inverse();
  fit.inverse = inverse / inverse(1, 1);
  return fit;
}

/// The whole table: the normal-view column from rough to smooth (each node starts from the
/// rougher one), then every row from normal to grazing view (each node from the previous one),
/// rows in parallel.
std::vector<Fit> fitTable(const Options& o) {
  std::vector<Fit> table(kN * kN);
  Params start(1.0, 0.0, 1.0, 0.0);
  for (int row = kN - 1; row >= 0; --row) {
    table[row * kN] = fitNode(row, 0, start, o);
    start = table[row * kN].params;
  }
  std::atomic<int> nextRow{0};
  auto worker = [&] {
    for (int row = nextRow++; row < kN; row = nextRow++) {
      for (int column = 1; column < kN; ++column) {
        table[row * kN + column] = fitNode(row, column, table[row * kN + column - 1].params, o);
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < o.threads; ++t) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();
  return table;
}

bool writeTable(const std::vector<Fit>& table, const Options& o, const std::string& command) {
  std::FILE* f = std::fopen(o.output.c_str(), "w");
  if (!f) return false;
  std::fprintf(
      f,
      "// Generated by tools/ltc_fit/ltc_fit.cpp; do not edit. Regenerate with\n"
      "//   %s\n"
      "// (docs/design.md section 7). LTC fit of GeoMR's GGX f n.l (lighting/src/brdf.cpp, "
      "F = 1).\n"
      "// kGgxTable[i][j]: perceptual roughness i / %d, sqrt(1 - n.v) = j / %d (n.v >= "
      "%g);\n"
      "// {m00, m02, m20, m22, norm, fresnel}, M^-1 = [[m00, 0, m02], [0, 1, 0], [m20, 0, "
      "m22]] in the\n"
      "// shading frame (z normal, x view on the tangent plane).\n"
      "// clang-format off\n"
      "constexpr float kGgxTable[%d][%d][6] = {\n",
      command.c_str(), kN - 1, kN - 1, kMinCosTheta, kN, kN);
  for (int row = 0; row < kN; ++row) {
    std::fprintf(f, "{\n");
    for (int column = 0; column < kN; ++column) {
      const Fit& e = table[row * kN + column];
      std::fprintf(f, "{%.8g, %.8g, %.8g, %.8g, %.8g, %.8g},\n", e.inverse(0, 0), e.inverse(0, 2),
                   e.inverse(2, 0), e.inverse(2, 2), e.moments.norm, e.moments.fresnel);
    }
    std::fprintf(f, "},\n");
  }
  std::fprintf(f, "};\n// clang-format on\n");
  return std::fclose(f) == 0;
}

/// --check: the compiled-in table against fresh Monte Carlo estimates. Returns the exit status.
int check(const Options& o) {
  std::printf(
      "row,column,roughness,cos_theta_v,l1_error,norm_table,norm_mc,fresnel_table,"
      "fresnel_mc\n");
  std::mt19937 rng(17);
  std::vector<double> l1;
  double worstNorm = 0.0;
  for (int row = 0; row < kN; ++row) {
    for (int column = 0; column < kN; ++column) {
      const geomr::ltc::GgxLobe lobe = geomr::ltc::tableNode(row, column);
      const GgxTarget target{node(row, column)};
      const Lobe ltc(lobe.inverseMatrix.cast<double>().inverse());
      const Moments mc = moments(target, o.checkSamples, &rng);
      const double error = distance(target, ltc, lobe.norm, o.checkSamples, 1.0, &rng) / mc.norm;
      l1.push_back(error);
      worstNorm = std::max(worstNorm, std::abs(lobe.norm - mc.norm) / mc.norm);
      std::printf("%d,%d,%.4f,%.6f,%.5f,%.6f,%.6f,%.6f,%.6f\n", row, column,
                  target.at.perceptualRoughness, target.at.v.z(), error, lobe.norm, mc.norm,
                  lobe.fresnel, mc.fresnel);
    }
  }
  std::vector<double> sorted = l1;
  std::sort(sorted.begin(), sorted.end());
  double mean = 0.0;
  for (double e : l1) mean += e / static_cast<double>(l1.size());
  auto quantile = [&](double q) {
    return sorted[static_cast<std::size_t>(q * (sorted.size() - 1))];
  };
  std::printf(
      "# L1 error / norm over %zu nodes: mean %.4f, median %.4f, 90%% %.4f, max %.4f; "
      "worst relative norm difference %.5f\n",
      l1.size(), mean, quantile(0.5), quantile(0.9), sorted.back(), worstNorm);
  return 0;
}

int usage(const char* message) {
  std::fprintf(stderr,
               "ltc_fit: %s\nusage: ltc_fit [--samples S] [--threads T] --output FILE\n"
               "       ltc_fit --check [--check-samples S]\n",
               message);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  std::string command = "build/tools/ltc_fit";  // as run from the repository root
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = nullptr;
    if (a == "--check") {
      o.check = true;
      command += " --check";
      continue;
    }
    if (a != "--output" && a != "--samples" && a != "--threads" && a != "--check-samples") {
      return usage(("unknown argument " + a).c_str());
    }
    if (!(v = value())) return usage((a + " needs a value").c_str());
    if (a != "--threads") command += " " + a + " " + v;  // threads do not change the table
    if (a == "--output") o.output = v;
    if (a == "--samples") o.samples = std::atoi(v);
    if (a == "--threads") o.threads = std::atoi(v);
    if (a == "--check-samples") o.checkSamples = std::atoi(v);
  }
  if (o.samples < 4 || o.checkSamples < 4 || o.threads < 1) {
    return usage("--samples and --check-samples must be >= 4, --threads >= 1");
  }
  if (o.check) return check(o);
  if (o.output.empty()) return usage("--output FILE (or --check) is required");
  const std::vector<Fit> table = fitTable(o);
  if (!writeTable(table, o, command)) {
    std::fprintf(stderr, "ltc_fit: cannot write %s\n", o.output.c_str());
    return 1;
  }
  return 0;
}
