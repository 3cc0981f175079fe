#pragma once
// GL plumbing shared by the GL modules (gbuffer/, lighting/, environment/): RAII owners of GL
// objects, shader programs built from the shader files embedded in the binary, GPU timer queries.
//
// This header includes the GL 4.5 core declarations; the image-level public headers
// (gbuffer.hpp, renderer.hpp) never include it, so apps do not see GL handles.

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>

#include <Eigen/Core>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace geomr::gl {

/// Move-only owner of one GL object name; `Destroy` deletes it.
template <void (*Destroy)(GLuint)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(GLuint id) : mId(id) {}
  ~Handle() { reset(); }
  Handle(Handle&& o) noexcept : mId(std::exchange(o.mId, 0)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      mId = std::exchange(o.mId, 0);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  GLuint id() const { return mId; }
  explicit operator bool() const { return mId != 0; }
  void reset() {
    if (mId) Destroy(mId);
    mId = 0;
  }

 private:
  GLuint mId = 0;
};

void destroyTexture(GLuint id);
void destroyBuffer(GLuint id);
void destroyFramebuffer(GLuint id);
void destroyVertexArray(GLuint id);
void destroyProgram(GLuint id);
void destroyQuery(GLuint id);

using Texture = Handle<destroyTexture>;
using Buffer = Handle<destroyBuffer>;
using Framebuffer = Handle<destroyFramebuffer>;
using VertexArray = Handle<destroyVertexArray>;
using Query = Handle<destroyQuery>;

/// Levels of a full mip chain of a `width` x `height` texture: 1 + floor(log2(max(width, height))).
int fullMipLevels(int width, int height);
/// An immutable 2D texture (glTextureStorage2D) with linear or nearest filtering, clamped.
Texture makeTexture2D(GLenum internalFormat, int width, int height, int levels = 1,
                      bool linear = false);
/// An immutable 2D array texture.
Texture makeTexture2DArray(GLenum internalFormat, int width, int height, int layers,
                           bool linear = false);
/// An immutable cube-map texture.
Texture makeTextureCube(GLenum internalFormat, int size, int levels, bool linear = true);
/// A buffer of `bytes` bytes with `data` (may be null), glNamedBufferStorage with dynamic storage.
Buffer makeBuffer(std::size_t bytes, const void* data);
/// A framebuffer with `colors` as colour attachments 0..n-1 (level 0) and `depth` (may be 0) as
/// depth attachment; draw buffers set. Throws geomr::Error if it is incomplete.
Framebuffer makeFramebuffer(std::initializer_list<GLuint> colors, GLuint depth);
/// A framebuffer with layer `layer` of the array texture `depthArray` as depth attachment only.
Framebuffer makeDepthLayerFramebuffer(GLuint depthArray, int layer);
/// A framebuffer with level `level` of the cube map (or array texture) `layers` as one layered
/// colour attachment: a geometry shader picks the face with gl_Layer (cube_faces.hpp). Throws
/// geomr::Error if it is incomplete.
Framebuffer makeLayeredFramebuffer(GLuint layers, int level = 0);

/// Where shader files come from: a module's embedded files, looked up by base name; empty when
/// the module has no such file.
using ShaderLookup = std::string_view (*)(std::string_view file);
/// The shared shader files of gl/shaders/ (full-screen triangle, layered cube-map rendering, cube
/// face directions), generated at build time.
std::string_view commonShaderSource(std::string_view file);

/// A linked program. Stages are shader file names; `#include "file.glsl"` lines are resolved
/// (once per file) from `lookups` in order, and `defines` is inserted after the #version line.
class Program {
 public:
  Program() = default;
  /// Throws geomr::Error with the compiler log naming the file when compiling or linking fails.
  Program(const std::vector<ShaderLookup>& lookups,
          std::initializer_list<std::pair<GLenum, std::string>> stages,
          const std::string& defines = "");
  GLuint id() const { return mProgram.id(); }
  void use() const;
  /// Location of a uniform (-1 when it is unused; setting -1 is a no-op in GL).
  GLint loc(const char* name) const;

  void set(const char* name, int v) const;
  void set(const char* name, float v) const;
  void set(const char* name, const Eigen::Vector2f& v) const;
  void set(const char* name, const Eigen::Vector3f& v) const;
  void set(const char* name, const Eigen::Vector4f& v) const;
  void set(const char* name, const Eigen::Matrix3f& m) const;
  void set(const char* name, const Eigen::Matrix4f& m) const;

 private:
  Handle<destroyProgram> mProgram;
  mutable std::unordered_map<std::string, GLint> mLocations;
};

/// GPU time per named pass, from GL_TIMESTAMP queries at each pass start (a pass ends where the
/// next begins, or at end()). Results are read after the frame (blocking on the queries).
class PassTimer {
 public:
  void begin(const std::string& pass);
  void end();
  /// Milliseconds per pass in begin() order, and clears the frame's queries.
  std::vector<std::pair<std::string, double>> collect();

 private:
  std::vector<std::pair<std::string, Query>> mQueries;
  bool mOpen = false;
};

/// One GL_TIME_ELAPSED query: GPU time of the commands between begin() and end(). Queries do
/// not nest; milliseconds() blocks until the result is there.
class ElapsedQuery {
 public:
  ElapsedQuery();
  void begin();
  void end();
  double milliseconds() const;

 private:
  Query mQuery;
};

/// GPU time (GL_TIME_ELAPSED) and wall time (CPU clock up to glFinish) of the GL commands `work`
/// issues, milliseconds. A GPU time above the wall time (a garbage result, as llvmpipe's first
/// query of a program) is returned as NaN.
std::pair<double, double> timeDraws(const std::function<void()>& work);
/// Wall time (CPU clock up to glFinish) of the GL commands `work` issues, milliseconds.
double timeWall(const std::function<void()>& work);

/// An empty vertex array for attribute-less draws (full-screen triangle: glDrawArrays(3)).
VertexArray makeEmptyVertexArray();

}  // namespace geomr::gl
