#pragma once
// CPU reference of the BRDF of docs/design.md section 7 (mirror of lighting/shaders/brdf.glsl), for
// tests and for fitting. Vectors are unit vectors in any one frame; n: normal, v: to the viewer, l:
// to the light.

#include <Eigen/Core>

namespace geomr::brdf {

constexpr float kPi = 3.14159265358979f;
constexpr float kMinPerceptualRoughness = 0.045f;

/// GGX / Trowbridge-Reitz normal distribution, alpha = perceptual roughness^2.
float distributionGgx(float NoH, float alpha);
/// Height-correlated Smith visibility V = G / (4 NoV NoL) (Lagarde and de Rousiers 2014).
float visibilitySmithGgxCorrelated(float NoV, float NoL, float alpha);
/// Schlick's Fresnel with f90 = 1.
Eigen::Vector3f fresnelSchlick(const Eigen::Vector3f& f0, float VoH);
/// Disney / Burley diffuse, including the 1 / pi.
float diffuseBurley(float NoV, float NoL, float LoH, float alpha);

/// Split-sum environment BRDF (A, B), E_spec = f0 A + B, by Karis's analytic fit ("Physically
/// based shading on mobile", 2014).
Eigen::Vector2f envBrdfApprox(float NoV, float perceptualRoughness);

enum class DiffuseModel { Lambert, Burley };

/// f(v, l) * max(n.l, 0): outgoing radiance per unit illuminance (at normal incidence) from l.
/// f = albedo (1 - E_spec(n.v)) Fd + D V F: the diffuse lobe only gets the energy the specular
/// lobe leaves, so energy is never created.
Eigen::Vector3f evaluateCos(const Eigen::Vector3f& n, const Eigen::Vector3f& v,
                            const Eigen::Vector3f& l, float perceptualRoughness,
                            const Eigen::Vector3f& albedo, const Eigen::Vector3f& f0,
                            DiffuseModel diffuse = DiffuseModel::Burley);

}  // namespace geomr::brdf
