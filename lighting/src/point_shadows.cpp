// Cube shadow maps of point lights (point_shadows.hpp).

#include "point_shadows.hpp"

#include <algorithm>
#include <string>

#include "geomr/core/error.hpp"
#include "geomr/gbuffer/gbuffer_textures.hpp"
#include "geomr/gl/cube_faces.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

/// Casters nearer to the light than this are clipped (metres).
constexpr float kNearPlane = 0.01f;

gl::Texture makeCubeDepthArray(int faceSize, int cubes) {
  GLuint t = 0;
  glCreateTextures(GL_TEXTURE_CUBE_MAP_ARRAY, 1, &t);
  glTextureStorage3D(t, 1, GL_DEPTH_COMPONENT32F, faceSize, faceSize, 6 * cubes);
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, GL_LINEAR);  // bilinear PCF per tap
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
  glTextureParameteri(t, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
  // Taps next to a face edge filter across it (no seam in the shadow boundary).
  glTextureParameteri(t, GL_TEXTURE_CUBE_MAP_SEAMLESS, GL_TRUE);
  return gl::Texture(t);
}

gl::Framebuffer makeLayeredDepthFramebuffer(GLuint layers) {
  GLuint f = 0;
  glCreateFramebuffers(1, &f);
  gl::Framebuffer fbo(f);
  glNamedFramebufferTexture(f, GL_DEPTH_ATTACHMENT, layers, 0);  // all layers: gl_Layer picks
  glNamedFramebufferDrawBuffer(f, GL_NONE);
  glNamedFramebufferReadBuffer(f, GL_NONE);
  const GLenum status = glCheckNamedFramebufferStatus(f, GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    throw Error("PointShadowMaps: cube shadow framebuffer incomplete (status " +
                std::to_string(status) + ")");
  }
  return fbo;
}

}  // namespace

PointShadowMaps::PointShadowMaps(int faceSize) : mFaceSize(faceSize) {
  if (faceSize < 16) throw PreconditionError("PointShadowMaps: faceSize must be >= 16");
  // The vertex stages are the 2D maps' (they include the G-Buffer's common.glsl).
  const std::vector<gl::ShaderLookup> lookups = {gl::lightingShaderSource, gl::gbufferShaderSource};
  mMesh = gl::Program(lookups, {{GL_VERTEX_SHADER, "shadow_mesh.vert"},
                                {GL_GEOMETRY_SHADER, "shadow_cube.geom"},
                                {GL_FRAGMENT_SHADER, "shadow_cube.frag"}});
  mReal = gl::Program(lookups, {{GL_VERTEX_SHADER, "shadow_real.vert"},
                                {GL_GEOMETRY_SHADER, "shadow_cube.geom"},
                                {GL_FRAGMENT_SHADER, "shadow_cube.frag"}});
}

void PointShadowMaps::reserve(const std::vector<Light>& lights, int maxLights) {
  const int shadowed =
      static_cast<int>(std::count_if(lights.begin(), lights.end(), [](const Light& l) {
        return l.shadows && l.type == Light::Type::Point;
      }));
  const int cubes = 2 * std::min(shadowed, maxLights);
  if (cubes <= mCubes) return;
  mMaps = makeCubeDepthArray(mFaceSize, cubes);
  mFbo = makeLayeredDepthFramebuffer(mMaps.id());
  mCubes = cubes;
}

void PointShadowMaps::beginCube(int cube, float range) {
  if (cube < 0 || cube >= mCubes) {
    throw PreconditionError("PointShadowMaps::beginCube: cube " + std::to_string(cube) +
                            " not reserved (" + std::to_string(mCubes) + " cubes)");
  }
  const float one = 1.0f;
  glClearTexSubImage(mMaps.id(), 0, 0, 0, 6 * cube, mFaceSize, mFaceSize, 6, GL_DEPTH_COMPONENT,
                     GL_FLOAT, &one);
  glBindFramebuffer(GL_FRAMEBUFFER, mFbo.id());
  glViewport(0, 0, mFaceSize, mFaceSize);
  const auto faces = gl::cubeFaceViewProjections(kNearPlane, range);
  for (const gl::Program* p : {&mMesh, &mReal}) {
    glProgramUniformMatrix4fv(p->id(), p->loc("uFaceClip"), 6, GL_FALSE, faces[0].data());
    p->set("uFirstLayer", 6 * cube);
    p->set("uInverseRange", 1.0f / range);
  }
}

Eigen::Matrix4f PointShadowMaps::lightFrame(const Eigen::Vector3f& position) {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.block<3, 1>(0, 3) = -position;
  return m;
}

float PointShadowMaps::normalOffsetPerMetre() const { return 2.0f / static_cast<float>(mFaceSize); }

void PointShadowMaps::bind(const gl::Program& lighting, GLuint unit) const {
  glBindTextureUnit(unit, mMaps.id());  // 0 (nothing) while no point light casts shadows
  lighting.set("uPointShadowMaps", static_cast<int>(unit));
  lighting.set("uPointShadowTexel", 2.0f / static_cast<float>(mFaceSize));
}

}  // namespace geomr
