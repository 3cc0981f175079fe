// Linearly transformed cosines on the CPU (ltc.hpp; mirror of shaders/ltc.glsl).

#include "geomr/lighting/ltc.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "geomr/core/error.hpp"
#include "geomr/lighting/brdf.hpp"

namespace geomr::ltc {

namespace {

#include "ltc_table.inc"

static_assert(sizeof(kGgxTable) == sizeof(float) * kTableSize * kTableSize * 6,
              "ltc_table.inc was generated for another grid size");

GgxLobe lobeFrom(const float* e) {
  GgxLobe lobe;
  lobe.inverseMatrix << e[0], 0.0f, e[1], 0.0f, 1.0f, 0.0f, e[2], 0.0f, e[3];
  lobe.norm = e[4];
  lobe.fresnel = e[5];
  return lobe;
}

/// Rows of the shading frame (x: v on the tangent plane, y = z x x, z: n).
Eigen::Matrix3d shadingFrame(const Eigen::Vector3d& n, const Eigen::Vector3d& v) {
  Eigen::Vector3d x = v - n * n.dot(v);
  if (x.norm() < 1e-9) x = n.unitOrthogonal();  // normal view: the lobe is isotropic
  x.normalize();
  Eigen::Matrix3d frame;
  frame.row(0) = x;
  frame.row(1) = n.cross(x);
  frame.row(2) = n;
  return frame;
}

/// The rectangle's corners relative to p in the shading frame, counter-clockwise around
/// emitDirection; empty where p lies behind the emitting side.
std::vector<Eigen::Vector3d> visibleCorners(const Rectangle& light, const Eigen::Vector3d& p,
                                            const Eigen::Matrix3d& frame) {
  if ((p - light.centre).dot(light.emitDirection) <= 0.0) return {};
  const Eigen::Vector3d c = light.centre - p;
  return {frame * (c - light.halfU - light.halfV), frame * (c + light.halfU - light.halfV),
          frame * (c + light.halfU + light.halfV), frame * (c - light.halfU + light.halfV)};
}

/// The polygon clipped to z >= 0 (Sutherland-Hodgman against one plane through the origin).
std::vector<Eigen::Vector3d> clipToHorizon(const std::vector<Eigen::Vector3d>& polygon) {
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    const Eigen::Vector3d& a = polygon[i];
    const Eigen::Vector3d& b = polygon[(i + 1) % polygon.size()];
    if (a.z() >= 0.0) out.push_back(a);
    if ((a.z() >= 0.0) != (b.z() >= 0.0)) out.push_back(a + (b - a) * (a.z() / (a.z() - b.z())));
  }
  return out;
}

}  // namespace

GgxLobe tableNode(int row, int column) {
  if (row < 0 || row >= kTableSize || column < 0 || column >= kTableSize) {
    throw PreconditionError("ltc::tableNode: node (" + std::to_string(row) + ", " +
                            std::to_string(column) + ") outside the " + std::to_string(kTableSize) +
                            " x " + std::to_string(kTableSize) + " table");
  }
  return lobeFrom(kGgxTable[row][column]);
}

GgxLobe lookupGgx(float perceptualRoughness, float NoV) {
  const float last = static_cast<float>(kTableSize - 1);
  const float r = std::clamp(perceptualRoughness, 0.0f, 1.0f) * last;
  const float s = std::sqrt(1.0f - std::clamp(NoV, 0.0f, 1.0f)) * last;
  const int r0 = std::min(static_cast<int>(r), kTableSize - 2);
  const int s0 = std::min(static_cast<int>(s), kTableSize - 2);
  const float fr = r - static_cast<float>(r0), fs = s - static_cast<float>(s0);
  float e[6];
  for (int k = 0; k < 6; ++k) {
    const float top = (1.0f - fs) * kGgxTable[r0][s0][k] + fs * kGgxTable[r0][s0 + 1][k];
    const float bottom = (1.0f - fs) * kGgxTable[r0 + 1][s0][k] + fs * kGgxTable[r0 + 1][s0 + 1][k];
    e[k] = (1.0f - fr) * top + fr * bottom;
  }
  return lobeFrom(e);
}

double clampedCosineIntegral(const std::vector<Eigen::Vector3d>& corners) {
  if (corners.size() < 3) {
    throw PreconditionError("ltc::clampedCosineIntegral: a polygon needs at least 3 corners, got " +
                            std::to_string(corners.size()));
  }
  const std::vector<Eigen::Vector3d> clipped = clipToHorizon(corners);
  if (clipped.size() < 3) return 0.0;
  double sum = 0.0;
  for (std::size_t i = 0; i < clipped.size(); ++i) {
    const Eigen::Vector3d a = clipped[i].normalized();
    const Eigen::Vector3d b = clipped[(i + 1) % clipped.size()].normalized();
    const Eigen::Vector3d c = a.cross(b);
    const double s = c.norm();
    // angle / sin(angle) with the angle from atan2, accurate for nearly parallel edges.
    const double w = s > 1e-12 ? std::atan2(s, a.dot(b)) / s : 1.0;
    sum += w * c.z();
  }
  return std::abs(sum) / (2.0 * M_PI);
}

Response shadeRectangle(const Rectangle& light, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                        const Eigen::Vector3d& v, float perceptualRoughness,
                        const Eigen::Vector3f& albedo, const Eigen::Vector3f& f0) {
  Response out;
  const Eigen::Matrix3d frame = shadingFrame(n, v);
  const std::vector<Eigen::Vector3d> corners = visibleCorners(light, p, frame);
  if (corners.empty()) return out;
  const float NoV = std::max(static_cast<float>(n.dot(v)), 1e-4f);
  const GgxLobe lobe = lookupGgx(perceptualRoughness, NoV);
  std::vector<Eigen::Vector3d> transformed;
  for (const Eigen::Vector3d& c : corners) {
    transformed.push_back(lobe.inverseMatrix.cast<double>() * c);
  }
  const double spec = clampedCosineIntegral(transformed);
  const Eigen::Vector3d f0d = f0.cast<double>();
  out.specular =
      spec * (f0d * (lobe.norm - lobe.fresnel) + Eigen::Vector3d::Constant(lobe.fresnel));
  // As brdf::evaluateCos: the diffuse lobe gets 1 - E_spec(n.v) of Karis's split-sum fit.
  const Eigen::Vector2f ab = brdf::envBrdfApprox(NoV, perceptualRoughness);
  const Eigen::Vector3f weight =
      (Eigen::Vector3f::Ones() - f0 * ab.x() - Eigen::Vector3f::Constant(ab.y()))
          .cwiseMax(0.0f)
          .cwiseMin(1.0f);
  out.diffuse = clampedCosineIntegral(corners) * albedo.cwiseProduct(weight).cast<double>();
  return out;
}

double lambertRectangle(const Rectangle& light, const Eigen::Vector3d& p,
                        const Eigen::Vector3d& n) {
  const std::vector<Eigen::Vector3d> corners =
      visibleCorners(light, p, shadingFrame(n, n.unitOrthogonal()));
  return corners.empty() ? 0.0 : clampedCosineIntegral(corners);
}

}  // namespace geomr::ltc
