// CPU reference BRDF (mirror of shaders/brdf.glsl; docs/design.md section 7).

#include "geomr/lighting/brdf.hpp"

#include <algorithm>
#include <cmath>

namespace geomr::brdf {

float distributionGgx(float NoH, float a) {
  const float a2 = a * a;
  const float f = (NoH * a2 - NoH) * NoH + 1.0f;
  return a2 / (kPi * f * f);
}

float visibilitySmithGgxCorrelated(float NoV, float NoL, float a) {
  const float a2 = a * a;
  const float gv = NoL * std::sqrt(NoV * NoV * (1.0f - a2) + a2);
  const float gl = NoV * std::sqrt(NoL * NoL * (1.0f - a2) + a2);
  return 0.5f / (gv + gl);
}

Eigen::Vector3f fresnelSchlick(const Eigen::Vector3f& f0, float VoH) {
  const float w = std::pow(1.0f - VoH, 5.0f);
  return f0 + (Eigen::Vector3f::Ones() - f0) * w;
}

float diffuseBurley(float NoV, float NoL, float LoH, float a) {
  const float f90 = 0.5f + 2.0f * a * LoH * LoH;
  const float l = 1.0f + (f90 - 1.0f) * std::pow(1.0f - NoL, 5.0f);
  const float v = 1.0f + (f90 - 1.0f) * std::pow(1.0f - NoV, 5.0f);
  return l * v / kPi;
}

Eigen::Vector2f envBrdfApprox(float NoV, float r) {
  const Eigen::Vector4f c0(-1.0f, -0.0275f, -0.572f, 0.022f), c1(1.0f, 0.0425f, 1.04f, -0.04f);
  const Eigen::Vector4f v = r * c0 + c1;
  const float a004 = std::min(v.x() * v.x(), std::exp2(-9.28f * NoV)) * v.x() + v.y();
  return Eigen::Vector2f(-1.04f * a004 + v.z(), 1.04f * a004 + v.w());
}

Eigen::Vector3f evaluateCos(const Eigen::Vector3f& n, const Eigen::Vector3f& v,
                            const Eigen::Vector3f& l, float perceptualRoughness,
                            const Eigen::Vector3f& albedo, const Eigen::Vector3f& f0,
                            DiffuseModel diffuse) {
  const float NoL = n.dot(l);
  if (NoL <= 0.0f) return Eigen::Vector3f::Zero();
  const float NoV = std::max(n.dot(v), 1e-4f);
  const Eigen::Vector3f h = (v + l).normalized();
  const float NoH = std::clamp(n.dot(h), 0.0f, 1.0f);
  const float LoH = std::clamp(l.dot(h), 0.0f, 1.0f);
  float a = std::max(perceptualRoughness, kMinPerceptualRoughness);
  a *= a;
  const Eigen::Vector3f fr =
      distributionGgx(NoH, a) * visibilitySmithGgxCorrelated(NoV, NoL, a) * fresnelSchlick(f0, LoH);
  const float fd = diffuse == DiffuseModel::Lambert ? 1.0f / kPi : diffuseBurley(NoV, NoL, LoH, a);
  const Eigen::Vector2f ab = envBrdfApprox(NoV, perceptualRoughness);
  const Eigen::Vector3f diffuseWeight =
      (Eigen::Vector3f::Ones() - (f0 * ab.x()).array().matrix() - Eigen::Vector3f::Constant(ab.y()))
          .cwiseMax(0.0f)
          .cwiseMin(1.0f);
  return (albedo.cwiseProduct(diffuseWeight) * fd + fr) * NoL;
}

}  // namespace geomr::brdf
