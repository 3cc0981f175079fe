// BRDF of docs/design.md section 7 (thesis Eq. 2.1-2.5, Algorithm 4.1), as in Filament and Lagarde and de
// Rousiers 2014. Mirrored on the CPU by lighting/src/brdf.cpp. alpha = perceptual roughness^2.
const float PI = 3.14159265358979;
const float kMinPerceptualRoughness = 0.045;

float D_GGX(float NoH, float a) {
  float a2 = a * a;
  float f = (NoH * a2 - NoH) * NoH + 1.0;
  return a2 / (PI * f * f);
}
// Height-correlated Smith visibility V = G / (4 NoV NoL).
float V_SmithGGXCorrelated(float NoV, float NoL, float a) {
  float a2 = a * a;
  float gv = NoL * sqrt(NoV * NoV * (1.0 - a2) + a2);
  float gl = NoV * sqrt(NoL * NoL * (1.0 - a2) + a2);
  return 0.5 / (gv + gl);
}
vec3 F_Schlick(vec3 f0, float VoH) { return f0 + (1.0 - f0) * pow(1.0 - VoH, 5.0); }
float F_Schlick1(float f0, float f90, float VoH) { return f0 + (f90 - f0) * pow(1.0 - VoH, 5.0); }
// Disney / Burley diffuse (Burley 2012), the 1/pi included.
float Fd_Burley(float NoV, float NoL, float LoH, float a) {
  float f90 = 0.5 + 2.0 * a * LoH * LoH;
  return F_Schlick1(1.0, f90, NoL) * F_Schlick1(1.0, f90, NoV) / PI;
}
float Fd_Lambert() { return 1.0 / PI; }

uniform int uDiffuseModel;  // 0 Lambert, 1 Burley

// Split-sum environment BRDF without a table (Karis 2014, "Physically based shading on mobile"):
// returns (A, B) with E = f0 A + B. Used when no DFG table is given.
vec2 envBrdfApprox(float NoV, float perceptualRoughness) {
  const vec4 c0 = vec4(-1.0, -0.0275, -0.572, 0.022);
  const vec4 c1 = vec4(1.0, 0.0425, 1.04, -0.04);
  vec4 r = perceptualRoughness * c0 + c1;
  float a004 = min(r.x * r.x, exp2(-9.28 * NoV)) * r.x + r.y;
  return vec2(-1.04, 1.04) * a004 + r.zw;
}

// f(v, l) n.l for a unit light: the radiance a surface returns per unit illuminance at normal
// incidence arriving from l.
vec3 brdfCos(vec3 n, vec3 v, vec3 l, float perceptualRoughness, vec3 albedo, vec3 f0) {
  float NoL = dot(n, l);
  if (NoL <= 0.0) return vec3(0.0);
  float NoV = max(dot(n, v), 1e-4);
  vec3 h = normalize(v + l);
  float NoH = clamp(dot(n, h), 0.0, 1.0);
  float LoH = clamp(dot(l, h), 0.0, 1.0);
  float a = max(perceptualRoughness, kMinPerceptualRoughness);
  a *= a;
  vec3 Fr = D_GGX(NoH, a) * V_SmithGGXCorrelated(NoV, NoL, a) * F_Schlick(f0, LoH);
  float Fd = uDiffuseModel == 0 ? Fd_Lambert() : Fd_Burley(NoV, NoL, LoH, a);
  // Energy the specular lobe reflects is not available to the diffuse one: scale the diffuse
  // term by 1 - E_spec(n.v) (E_spec = f0 A + B of the split sum), so energy is never created.
  vec2 ab = envBrdfApprox(NoV, perceptualRoughness);
  vec3 diffuseWeight = clamp(1.0 - (f0 * ab.x + ab.y), 0.0, 1.0);
  return (albedo * diffuseWeight * Fd + Fr) * NoL;
}

