#pragma once
// Rectangular area lights by linearly transformed cosines (LTC; Heitz, Dupuy, Hill and Neubelt
// 2016, "Real-time polygonal-light shading with linearly transformed cosines"; docs/design.md
// section 7). CPU mirror of lighting/shaders/ltc.glsl, for tests and tools. The GGX lobe
// f n.l (F = 1) of lighting/brdf.hpp is approximated per (perceptual roughness, n.v) by
// norm x D_o(M^-1 w) |M^-1| / |M^-1 w|^3, D_o = max(z, 0) / pi, with M^-1 from the table that
// tools/ltc_fit fitted (lighting/src/ltc_table.inc). Diffuse is the same integral with M^-1 = I,
// which is Lambert's exact polygon irradiance.
//
// Shading frame: z the normal, x the view direction projected onto the tangent plane, y = z x x.

#include <vector>

#include <Eigen/Core>

namespace geomr::ltc {

/// Grid of the fitted table: kTableSize x kTableSize nodes, node (i, j) at perceptual roughness
/// i / (kTableSize - 1) and sqrt(1 - n.v) = j / (kTableSize - 1).
constexpr int kTableSize = 64;

/// The fitted lobe at one (perceptual roughness, n.v).
struct GgxLobe {
  /// M^-1 in the shading frame, scaled so that its (1, 1) entry is 1 (the scale of M^-1 does not
  /// change the distribution): [[m00, 0, m02], [0, 1, 0], [m20, 0, m22]].
  Eigen::Matrix3f inverseMatrix = Eigen::Matrix3f::Identity();
  float norm = 1.0f;     ///< int D V n.l dw with F = 1: the lobe's directional albedo
  float fresnel = 0.0f;  ///< int D V (1 - v.h)^5 n.l dw: E_spec = f0 (norm - fresnel) + fresnel
};

/// The table entry at node (row, column), 0 <= row, column < kTableSize (row: roughness).
/// Throws PreconditionError outside the grid.
GgxLobe tableNode(int row, int column);

/// The lobe at perceptual roughness r and n.v (both clamped to [0, 1]), bilinear between the
/// nodes exactly as the shader's texture lookup.
GgxLobe lookupGgx(float perceptualRoughness, float NoV);

/// int_P D_o(w) dw for the polygon with corners `corners` (directions from the shading point,
/// any length, in a frame whose z is the cosine's axis; at least 3, planar, simple): the polygon
/// is clipped to the upper hemisphere (z >= 0), then Lambert's edge sum
/// 1 / (2 pi) |sum_i angle(v_i, v_i+1) z . (v_i x v_i+1) / |v_i x v_i+1||. Two-sided.
/// Throws PreconditionError for fewer than 3 corners.
double clampedCosineIntegral(const std::vector<Eigen::Vector3d>& corners);

/// A one-sided emitting rectangle (the renderer's area light), any one frame, metres.
struct Rectangle {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d halfU = Eigen::Vector3d::UnitX();          ///< half extent along the first side
  Eigen::Vector3d halfV = Eigen::Vector3d::UnitY();          ///< half extent along the second side
  Eigen::Vector3d emitDirection = Eigen::Vector3d::UnitZ();  ///< emits to this side only
};

/// Outgoing radiance per unit emitted radiance at p (normal n, to-viewer v, unit vectors) from
/// `light`, split as GeoMR's BRDF (lighting/brdf.hpp, Lambert diffuse): the specular and diffuse
/// terms. 0 where p lies behind the emitting side.
struct Response {
  Eigen::Vector3d specular = Eigen::Vector3d::Zero();
  Eigen::Vector3d diffuse = Eigen::Vector3d::Zero();
};
Response shadeRectangle(const Rectangle& light, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                        const Eigen::Vector3d& v, float perceptualRoughness,
                        const Eigen::Vector3f& albedo, const Eigen::Vector3f& f0);

/// The irradiance at p (normal n) per unit emitted radiance from `light`, over pi: the radiance
/// a white Lambertian returns (the shadow ratio's term). Exact (M^-1 = I).
double lambertRectangle(const Rectangle& light, const Eigen::Vector3d& p, const Eigen::Vector3d& n);

}  // namespace geomr::ltc
