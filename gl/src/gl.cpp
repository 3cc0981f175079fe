// RAII GL objects, programs from embedded shader files, GPU timer queries.

#include "geomr/gl/gl.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"

namespace geomr::gl {

void destroyTexture(GLuint id) { glDeleteTextures(1, &id); }
void destroyBuffer(GLuint id) { glDeleteBuffers(1, &id); }
void destroyFramebuffer(GLuint id) { glDeleteFramebuffers(1, &id); }
void destroyVertexArray(GLuint id) { glDeleteVertexArrays(1, &id); }
void destroyProgram(GLuint id) { glDeleteProgram(id); }
void destroyQuery(GLuint id) { glDeleteQueries(1, &id); }

namespace {
void setSampling(GLuint t, bool linear, int levels) {
  glTextureParameteri(t, GL_TEXTURE_MIN_FILTER,
                      linear ? (levels > 1 ? GL_LINEAR_MIPMAP_LINEAR : GL_LINEAR) : GL_NEAREST);
  glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, linear ? GL_LINEAR : GL_NEAREST);
  glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTextureParameteri(t, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}
}  // namespace

int fullMipLevels(int width, int height) {
  return 1 + static_cast<int>(std::floor(std::log2(std::max({width, height, 1}))));
}

Texture makeTexture2D(GLenum internalFormat, int width, int height, int levels, bool linear) {
  GLuint t = 0;
  glCreateTextures(GL_TEXTURE_2D, 1, &t);
  glTextureStorage2D(t, levels, internalFormat, width, height);
  setSampling(t, linear, levels);
  return Texture(t);
}

Texture makeTexture2DArray(GLenum internalFormat, int width, int height, int layers, bool linear) {
  GLuint t = 0;
  glCreateTextures(GL_TEXTURE_2D_ARRAY, 1, &t);
  glTextureStorage3D(t, 1, internalFormat, width, height, layers);
  setSampling(t, linear, 1);
  return Texture(t);
}

Texture makeTextureCube(GLenum internalFormat, int size, int levels, bool linear) {
  GLuint t = 0;
  glCreateTextures(GL_TEXTURE_CUBE_MAP, 1, &t);
  glTextureStorage2D(t, levels, internalFormat, size, size);
  setSampling(t, linear, levels);
  glTextureParameteri(t, GL_TEXTURE_CUBE_MAP_SEAMLESS, GL_TRUE);
  return Texture(t);
}

Buffer makeBuffer(std::size_t bytes, const void* data) {
  GLuint b = 0;
  glCreateBuffers(1, &b);
  glNamedBufferStorage(b, static_cast<GLsizeiptr>(bytes), data, GL_DYNAMIC_STORAGE_BIT);
  return Buffer(b);
}

namespace {
void checkComplete(GLuint f) {
  const GLenum status = glCheckNamedFramebufferStatus(f, GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    std::ostringstream s;
    s << "framebuffer incomplete (status 0x" << std::hex << status << ")";
    throw Error(s.str());
  }
}
}  // namespace

Framebuffer makeFramebuffer(std::initializer_list<GLuint> colors, GLuint depth) {
  GLuint f = 0;
  glCreateFramebuffers(1, &f);
  std::vector<GLenum> buffers;
  GLenum i = 0;
  for (GLuint c : colors) {
    glNamedFramebufferTexture(f, GL_COLOR_ATTACHMENT0 + i, c, 0);
    buffers.push_back(GL_COLOR_ATTACHMENT0 + i);
    ++i;
  }
  if (depth) glNamedFramebufferTexture(f, GL_DEPTH_ATTACHMENT, depth, 0);
  if (buffers.empty()) {
    glNamedFramebufferDrawBuffer(f, GL_NONE);
  } else {
    glNamedFramebufferDrawBuffers(f, static_cast<GLsizei>(buffers.size()), buffers.data());
  }
  checkComplete(f);
  return Framebuffer(f);
}

Framebuffer makeDepthLayerFramebuffer(GLuint depthArray, int layer) {
  GLuint f = 0;
  glCreateFramebuffers(1, &f);
  glNamedFramebufferTextureLayer(f, GL_DEPTH_ATTACHMENT, depthArray, 0, layer);
  glNamedFramebufferDrawBuffer(f, GL_NONE);
  glNamedFramebufferReadBuffer(f, GL_NONE);
  checkComplete(f);
  return Framebuffer(f);
}

Framebuffer makeLayeredFramebuffer(GLuint layers, int level) {
  GLuint f = 0;
  glCreateFramebuffers(1, &f);
  Framebuffer fbo(f);
  glNamedFramebufferTexture(f, GL_COLOR_ATTACHMENT0, layers, level);  // all layers
  glNamedFramebufferDrawBuffer(f, GL_COLOR_ATTACHMENT0);
  checkComplete(f);
  return fbo;
}

namespace {

std::string_view find(const std::vector<ShaderLookup>& lookups, const std::string& file) {
  for (ShaderLookup l : lookups) {
    std::string_view s = l(file);
    if (!s.empty()) return s;
  }
  throw Error("shader file '" + file + "' is not embedded in this binary");
}

/// Resolves #include "x" lines; each file is included once.
void expand(const std::vector<ShaderLookup>& lookups, const std::string& file,
            std::set<std::string>& seen, std::string& out) {
  if (!seen.insert(file).second) return;
  std::istringstream in{std::string(find(lookups, file))};
  std::string line;
  while (std::getline(in, line)) {
    const auto p = line.find("#include \"");
    if (p != std::string::npos && line.find_first_not_of(' ') == p) {
      const auto q = line.find('"', p + 10);
      expand(lookups, line.substr(p + 10, q - p - 10), seen, out);
    } else {
      out += line;
      out += '\n';
    }
  }
}

GLuint compile(GLenum stage, const std::string& file, const std::string& source) {
  const GLuint s = glCreateShader(stage);
  const char* text = source.c_str();
  glShaderSource(s, 1, &text, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint n = 0;
    glGetShaderiv(s, GL_INFO_LOG_LENGTH, &n);
    std::string log(static_cast<std::size_t>(std::max(n, 1)), '\0');
    glGetShaderInfoLog(s, n, nullptr, log.data());
    glDeleteShader(s);
    throw Error("shader '" + file + "' does not compile: " + log);
  }
  return s;
}

}  // namespace

Program::Program(const std::vector<ShaderLookup>& lookups,
                 std::initializer_list<std::pair<GLenum, std::string>> stages,
                 const std::string& defines) {
  mProgram = Handle<destroyProgram>(glCreateProgram());
  std::vector<GLuint> shaders;
  std::string names;
  for (const auto& [stage, file] : stages) {
    std::set<std::string> seen;
    std::string text;
    expand(lookups, file, seen, text);
    if (!defines.empty()) {
      const auto eol = text.find('\n');
      text.insert(eol + 1, defines + "\n");
    }
    shaders.push_back(compile(stage, file, text));
    glAttachShader(mProgram.id(), shaders.back());
    names += (names.empty() ? "" : "+") + file;
  }
  glLinkProgram(mProgram.id());
  for (GLuint s : shaders) glDeleteShader(s);
  GLint ok = 0;
  glGetProgramiv(mProgram.id(), GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint n = 0;
    glGetProgramiv(mProgram.id(), GL_INFO_LOG_LENGTH, &n);
    std::string log(static_cast<std::size_t>(std::max(n, 1)), '\0');
    glGetProgramInfoLog(mProgram.id(), n, nullptr, log.data());
    throw Error("program '" + names + "' does not link: " + log);
  }
}

void Program::use() const { glUseProgram(mProgram.id()); }

GLint Program::loc(const char* name) const {
  auto it = mLocations.find(name);
  if (it != mLocations.end()) return it->second;
  const GLint l = glGetUniformLocation(mProgram.id(), name);
  mLocations.emplace(name, l);
  return l;
}

void Program::set(const char* name, int v) const { glProgramUniform1i(id(), loc(name), v); }
void Program::set(const char* name, float v) const { glProgramUniform1f(id(), loc(name), v); }
void Program::set(const char* name, const Eigen::Vector2f& v) const {
  glProgramUniform2fv(id(), loc(name), 1, v.data());
}
void Program::set(const char* name, const Eigen::Vector3f& v) const {
  glProgramUniform3fv(id(), loc(name), 1, v.data());
}
void Program::set(const char* name, const Eigen::Vector4f& v) const {
  glProgramUniform4fv(id(), loc(name), 1, v.data());
}
void Program::set(const char* name, const Eigen::Matrix3f& m) const {
  glProgramUniformMatrix3fv(id(), loc(name), 1, GL_FALSE, m.data());  // Eigen: column-major
}
void Program::set(const char* name, const Eigen::Matrix4f& m) const {
  glProgramUniformMatrix4fv(id(), loc(name), 1, GL_FALSE, m.data());
}

// Timestamps (glQueryCounter) between consecutive pass starts: robust where drivers mis-handle
// GL_TIME_ELAPSED ranges without draws.
void PassTimer::begin(const std::string& pass) {
  GLuint q = 0;
  glCreateQueries(GL_TIMESTAMP, 1, &q);
  glQueryCounter(q, GL_TIMESTAMP);
  mQueries.emplace_back(pass, Query(q));
  mOpen = true;
}

void PassTimer::end() {
  if (!mOpen) return;
  GLuint q = 0;
  glCreateQueries(GL_TIMESTAMP, 1, &q);
  glQueryCounter(q, GL_TIMESTAMP);
  mQueries.emplace_back("", Query(q));
  mOpen = false;
}

std::vector<std::pair<std::string, double>> PassTimer::collect() {
  end();
  std::vector<std::pair<std::string, double>> out;
  std::vector<GLuint64> stamps(mQueries.size(), 0);
  for (std::size_t i = 0; i < mQueries.size(); ++i) {
    glGetQueryObjectui64v(mQueries[i].second.id(), GL_QUERY_RESULT, &stamps[i]);
  }
  for (std::size_t i = 0; i + 1 < mQueries.size(); ++i) {
    if (mQueries[i].first.empty()) continue;
    out.emplace_back(mQueries[i].first, static_cast<double>(stamps[i + 1] - stamps[i]) * 1e-6);
  }
  mQueries.clear();
  return out;
}

ElapsedQuery::ElapsedQuery() {
  GLuint q = 0;
  glCreateQueries(GL_TIME_ELAPSED, 1, &q);
  mQuery = Query(q);
}

void ElapsedQuery::begin() { glBeginQuery(GL_TIME_ELAPSED, mQuery.id()); }
void ElapsedQuery::end() { glEndQuery(GL_TIME_ELAPSED); }

double ElapsedQuery::milliseconds() const {
  GLuint64 ns = 0;
  glGetQueryObjectui64v(mQuery.id(), GL_QUERY_RESULT, &ns);
  return static_cast<double>(ns) * 1e-6;
}

std::pair<double, double> timeDraws(const std::function<void()>& work) {
  ElapsedQuery query;
  const Stopwatch clock;
  query.begin();
  work();
  query.end();
  glFinish();
  const double wall = clock.elapsedMs();
  const double gpu = query.milliseconds();
  return {gpu <= wall ? gpu : std::numeric_limits<double>::quiet_NaN(), wall};
}

double timeWall(const std::function<void()>& work) {
  const Stopwatch clock;
  work();
  glFinish();
  return clock.elapsedMs();
}

VertexArray makeEmptyVertexArray() {
  GLuint v = 0;
  glCreateVertexArrays(1, &v);
  return VertexArray(v);
}

}  // namespace geomr::gl
