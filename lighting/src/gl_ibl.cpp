#include "geomr/lighting/gl_ibl.hpp"

#include <cmath>
#include <string>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/gl/texture_io.hpp"
#include "lighting_gl.hpp"

namespace geomr {

namespace {

bool isPowerOfTwo(int n) { return n > 0 && (n & (n - 1)) == 0; }

}  // namespace

struct GlPrefilter::Impl {
  GlContext& context;
  gl::Program program;
  gl::VertexArray vao = gl::makeEmptyVertexArray();
  gl::Framebuffer fbo;  // the level being drawn
  gl::Buffer samples;
  std::size_t samplesBytes = 0;
  gl::Texture source;  // the environment with its full mip chain
  int sourceSize = 0;
  GlTiming timing;

  explicit Impl(GlContext& c) : context(c) {
    context.makeCurrent();
    program = gl::Program({gl::lightingShaderSource, gl::commonShaderSource},
                          {{GL_VERTEX_SHADER, "fullscreen.vert"},
                           {GL_GEOMETRY_SHADER, "cube_layers.geom"},
                           {GL_FRAGMENT_SHADER, "prefilter.frag"}});
    context.checkErrors("GlPrefilter");
  }

  /// The environment as an RGB32F cube map with its box-filtered mip chain (glGenerateMipmap).
  void upload(const Cubemap& environment) {
    environment.validate("GlPrefilter");
    if (environment.type() != CV_32FC3 || !isPowerOfTwo(environment.size())) {
      throw PreconditionError("GlPrefilter: expected a CV_32FC3 cube map with power-of-two faces");
    }
    const int n = environment.size();
    if (!source || sourceSize != n) {
      source = gl::makeTextureCube(GL_RGB32F, n, gl::fullMipLevels(n, n), true);
      sourceSize = n;
    }
    gl::uploadCubeFaces(source.id(), 0, environment.faces);
    glGenerateTextureMipmap(source.id());
  }

  /// Uploads the sample sets of all draws of one call into one buffer (written once, before the
  /// draws); returns the offset of each set.
  std::vector<int> setSamples(const std::vector<std::vector<FilterSample>>& sets) {
    std::vector<float> data;
    std::vector<int> offsets;
    for (const auto& set : sets) {
      offsets.push_back(static_cast<int>(data.size() / 8));
      for (const FilterSample& s : set) {
        data.insert(data.end(), {s.direction[0], s.direction[1], s.direction[2], s.weight, s.lod,
                                 0.0f, 0.0f, 0.0f});
      }
    }
    if (data.empty()) data.resize(8, 0.0f);
    const std::size_t bytes = data.size() * sizeof(float);
    if (!samples || samplesBytes < bytes) {
      samples = gl::makeBuffer(bytes, nullptr);
      samplesBytes = bytes;
    }
    glNamedBufferSubData(samples.id(), 0, static_cast<GLsizeiptr>(bytes), data.data());
    return offsets;
  }

  void useSamples(int offset, std::size_t count) {
    program.set("uSampleOffset", offset);
    program.set("uSampleCount", static_cast<int>(count));
  }

  /// Renders all six faces of level `level` (size texels) of `target` in one layered draw.
  void draw(GLuint target, int level, int size) {
    fbo = gl::makeLayeredFramebuffer(target, level);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo.id());
    glViewport(0, 0, size, size);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    // Core GL filters cube maps across face edges only with the global switch (the per-texture
    // parameter of gl::makeTextureCube needs ARB_seamless_cubemap_per_texture).
    glEnable(GL_TEXTURE_CUBE_MAP_SEAMLESS);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, samples.id());
    program.set("uFaceSize", size);
    glDrawArrays(GL_TRIANGLES, 0, 3);
  }

  void bindCommon() {
    program.use();
    glBindVertexArray(vao.id());
    glBindTextureUnit(0, source.id());
    program.set("uEnvironment", 0);
  }
};

GlPrefilter::GlPrefilter(GlContext& context) : mImpl(std::make_unique<Impl>(context)) {}
GlPrefilter::~GlPrefilter() = default;

const GlTiming& GlPrefilter::lastTiming() const { return mImpl->timing; }

std::vector<Cubemap> GlPrefilter::prefilterSpecular(const Cubemap& environment,
                                                    const SpecularOptions& o) {
  o.validate();
  Impl& m = *mImpl;
  m.context.makeCurrent();
  m.timing = {};
  GlOperationTimer timer;
  timer.upload([&] { m.upload(environment); });
  gl::Texture target = gl::makeTextureCube(GL_RGBA32F, o.size, o.levels, true);
  std::vector<std::vector<FilterSample>> sets;
  for (int i = 0; i < o.levels; ++i) {
    const float r = static_cast<float>(i) / (o.levels - 1);
    // Roughness 0 has no samples: one fetch at the texel direction (below).
    sets.push_back(r > 0.0f ? ggxFilterSamples(r * r, o.samples, m.sourceSize, o.lodBias)
                            : std::vector<FilterSample>{});
  }
  const std::vector<int> offsets = m.setSamples(sets);
  timer.draws([&] {
    m.bindCommon();
    for (int i = 0; i < o.levels; ++i) {
      const int size = o.size >> i;
      // Roughness 0: the environment at the output size; the texel centres of a face half the
      // source's size sit between 2 x 2 source texels, so the lod of the matching mip reproduces
      // the CPU's resampling from the box-filtered chain.
      m.program.set("uLod", std::max(0.0f, std::log2(static_cast<float>(m.sourceSize) / size)));
      m.useSamples(offsets[i], sets[i].size());
      m.draw(target.id(), i, size);
    }
  });
  m.timing = timer.timing();
  std::vector<Cubemap> levels(o.levels);
  for (int i = 0; i < o.levels; ++i) {
    gl::readCubeFaces(target.id(), i, o.size >> i, CV_32FC3, levels[i].faces);
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  m.context.checkErrors("GlPrefilter::prefilterSpecular");
  return levels;
}

Cubemap GlPrefilter::irradianceImportanceSampled(const Cubemap& environment, int size, int samples,
                                                 float lodBias) {
  if (size < 1 || samples < 1) {
    throw PreconditionError("GlPrefilter::irradianceImportanceSampled: size or samples < 1");
  }
  Impl& m = *mImpl;
  m.context.makeCurrent();
  m.timing = {};
  GlOperationTimer timer;
  timer.upload([&] { m.upload(environment); });
  gl::Texture target = gl::makeTextureCube(GL_RGBA32F, size, 1, true);
  const std::vector<FilterSample> set = cosineFilterSamples(samples, m.sourceSize, lodBias);
  m.useSamples(m.setSamples({set})[0], set.size());
  timer.draws([&] {
    m.bindCommon();
    m.draw(target.id(), 0, size);
  });
  m.timing = timer.timing();
  Cubemap out;
  gl::readCubeFaces(target.id(), 0, size, CV_32FC3, out.faces);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  m.context.checkErrors("GlPrefilter::irradianceImportanceSampled");
  return out;
}

void GlPrefilter::refilter(PrefilteredEnvironment& probe, const Cubemap& environment,
                           const PrefilterOptions& o) {
  probe.specular = prefilterSpecular(environment, o.specular);
  GlTiming total = mImpl->timing;
  if (o.diffuse == DiffuseMethod::ImportanceSampled) {
    probe.irradiance = irradianceImportanceSampled(environment, o.irradianceSize, o.diffuseSamples);
    total += mImpl->timing;
  } else {
    const Stopwatch cpu;
    probe.irradiance = irradianceCubemap(projectSphericalHarmonics(environment), o.irradianceSize);
    total.cpuMs = cpu.elapsedMs();
    total.wallMs += total.cpuMs;
  }
  mImpl->timing = total;
}

}  // namespace geomr
