#include "geomr/environment/gl_environment.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/core/image_contract.hpp"
#include "geomr/gl/cube_faces.hpp"
#include "geomr/gl/gl.hpp"
#include "geomr/gl/gl_context.hpp"
#include "geomr/gl/texture_io.hpp"

namespace geomr {

namespace gl {
/// The shader files of environment/shaders/ (generated at build time).
std::string_view environmentShaderSource(std::string_view file);
}  // namespace gl

namespace {

/// A float RGB 2D texture of the camera image, bilinear (trilinear with mipmaps), clamp-to-edge.
class ImageTexture {
 public:
  explicit ImageTexture(bool mipmaps) : mMipmaps(mipmaps) {}
  void upload(const cv::Mat& image) {
    if (!mTexture || mSize != image.size()) {
      const int levels = mMipmaps ? gl::fullMipLevels(image.cols, image.rows) : 1;
      mTexture = gl::makeTexture2D(GL_RGB32F, image.cols, image.rows, levels, true);
      mSize = image.size();
    }
    gl::uploadImage(mTexture.id(), image);
    if (mMipmaps) glGenerateTextureMipmap(mTexture.id());
  }
  GLuint id() const { return mTexture.id(); }

 private:
  bool mMipmaps;
  gl::Texture mTexture;
  cv::Size mSize;
};

}  // namespace

// --- GlLookupTexture -----------------------------------------------------------------------------

struct GlLookupTexture::Impl {
  GlContext& context;
  cv::Size imageSize;
  int faceSize;
  LutFormat format;
  gl::Program program;
  gl::VertexArray vao = gl::makeEmptyVertexArray();
  gl::Texture lut, target;
  gl::Framebuffer fbo;
  ImageTexture image{false};
  GlTiming timing;

  Impl(GlContext& c, const LookupTexture& l, LutFormat f)
      : context(c), imageSize(l.imageSize()), faceSize(l.faceSize()), format(f) {
    context.makeCurrent();
    program = gl::Program({gl::environmentShaderSource, gl::commonShaderSource},
                          {{GL_VERTEX_SHADER, "fullscreen.vert"},
                           {GL_GEOMETRY_SHADER, "cube_layers.geom"},
                           {GL_FRAGMENT_SHADER, "lut_apply.frag"}});
    // Float coordinates uploaded into RG16F are rounded by the driver (round to nearest).
    lut = gl::makeTextureCube(f == LutFormat::Rg16f ? GL_RG16F : GL_RG32F, faceSize, 1, false);
    gl::uploadCubeFaces(lut.id(), 0, l.coordinates().faces);
    target = gl::makeTextureCube(GL_RGBA32F, faceSize, 1, false);
    fbo = gl::makeLayeredFramebuffer(target.id());
    context.checkErrors("GlLookupTexture");
  }
};

GlLookupTexture::GlLookupTexture(GlContext& context, const LookupTexture& lut, LutFormat format)
    : mImpl(std::make_unique<Impl>(context, lut, format)) {}
GlLookupTexture::~GlLookupTexture() = default;

void GlLookupTexture::render(const cv::Mat& input) {
  Impl& m = *mImpl;
  requireImage(input, CV_32FC3, m.imageSize, "GlLookupTexture::render");
  m.context.makeCurrent();
  m.timing = {};
  GlOperationTimer timer;
  timer.upload([&] { m.image.upload(input); });
  timer.draws([&] {
    glBindFramebuffer(GL_FRAMEBUFFER, m.fbo.id());
    glViewport(0, 0, m.faceSize, m.faceSize);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    m.program.use();
    glBindVertexArray(m.vao.id());
    glBindTextureUnit(0, m.lut.id());
    glBindTextureUnit(1, m.image.id());
    m.program.set("uLut", 0);
    m.program.set("uImage", 1);
    m.program.set("uFaceSize", m.faceSize);
    glDrawArrays(GL_TRIANGLES, 0, 3);  // one draw, six layers
  });
  m.timing = timer.timing();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  m.context.checkErrors("GlLookupTexture::render");
}

void GlLookupTexture::readBack(Cubemap& out) const {
  mImpl->context.makeCurrent();
  gl::readCubeFaces(mImpl->target.id(), 0, mImpl->faceSize, CV_32FC3, out.faces);
  mImpl->context.checkErrors("GlLookupTexture::readBack");
}

void GlLookupTexture::apply(const cv::Mat& image, Cubemap& out) {
  render(image);
  readBack(out);
}

Cubemap GlLookupTexture::apply(const cv::Mat& image) {
  Cubemap out;
  apply(image, out);
  return out;
}

cv::Size GlLookupTexture::imageSize() const { return mImpl->imageSize; }
int GlLookupTexture::faceSize() const { return mImpl->faceSize; }
LutFormat GlLookupTexture::format() const { return mImpl->format; }
const GlTiming& GlLookupTexture::lastTiming() const { return mImpl->timing; }

// --- GlStitcher
// ------------------------------------------------------------------------------------

struct GlStitcher::Impl {
  GlContext& context;
  StitchingOptions options;
  gl::Program program;
  gl::VertexArray vao = gl::makeEmptyVertexArray();
  gl::Texture target;
  gl::Framebuffer fbo;
  ImageTexture image;
  std::size_t frames = 0;
  GlTiming timing;

  Impl(GlContext& c, const StitchingOptions& o) : context(c), options(o), image(o.prefilterImage) {
    options.validate();
    context.makeCurrent();
    program = gl::Program({gl::environmentShaderSource}, {{GL_VERTEX_SHADER, "stitch.vert"},
                                                          {GL_GEOMETRY_SHADER, "stitch.geom"},
                                                          {GL_FRAGMENT_SHADER, "stitch.frag"}});
    target = gl::makeTextureCube(GL_RGBA32F, options.faceSize, 1, false);
    fbo = gl::makeLayeredFramebuffer(target.id());
    context.checkErrors("GlStitcher");
  }

  void clear() {
    const float zero[4] = {0, 0, 0, 0};
    glClearTexImage(target.id(), 0, GL_RGBA, GL_FLOAT, zero);
    frames = 0;
  }
};

GlStitcher::GlStitcher(GlContext& context, const StitchingOptions& options)
    : mImpl(std::make_unique<Impl>(context, options)) {
  mImpl->clear();
}
GlStitcher::~GlStitcher() = default;

void GlStitcher::reset() {
  mImpl->context.makeCurrent();
  mImpl->clear();
}

void GlStitcher::add(const cv::Mat& input, const CameraIntrinsics& k, const RigidTransform& pose) {
  requireImage(input, CV_32FC3, cv::Size(k.width, k.height), "GlStitcher::add");
  Impl& m = *mImpl;
  const StitchingGeometry g = stitchingGeometry(k, pose, m.options);
  // Face projections from the probe: every quad point inside a face's frustum lies at distance
  // >= planeOffset, so its axis component is >= planeOffset / sqrt(3); near below that clips
  // only what is behind the face.
  const double planeOffset = g.farPlane[3];
  double farthest = 0.0;
  for (const Eigen::Vector3d& c : g.corners) farthest = std::max(farthest, c.norm());
  const float near = static_cast<float>(std::max(0.25 * planeOffset, 1e-6 * farthest));
  const float far = static_cast<float>(2.0 * farthest + 1.0);
  const auto faces = gl::cubeFaceViewProjections(near, far);

  m.context.makeCurrent();
  m.timing = {};
  GlOperationTimer timer;
  timer.upload([&] { m.image.upload(input); });
  timer.draws([&] {
    glBindFramebuffer(GL_FRAMEBUFFER, m.fbo.id());
    glViewport(0, 0, m.options.faceSize, m.options.faceSize);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glEnable(GL_BLEND);
    glBlendEquation(GL_FUNC_ADD);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    m.program.use();
    glBindVertexArray(m.vao.id());
    glBindTextureUnit(0, m.image.id());
    m.program.set("uImage", 0);
    m.program.set("uBias", m.options.bias);
    float corners[12];
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 3; ++j) corners[3 * i + j] = static_cast<float>(g.corners[i][j]);
    glProgramUniform3fv(m.program.id(), m.program.loc("uCorners[0]"), 4, corners);
    glProgramUniformMatrix4fv(m.program.id(), m.program.loc("uFaceViewProjection[0]"), 6, GL_FALSE,
                              faces[0].data());
    glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);  // one draw, six layers
  });
  m.timing = timer.timing();
  glDisable(GL_BLEND);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  ++m.frames;
  m.context.checkErrors("GlStitcher::add");
}

void GlStitcher::readBack(Cubemap& premultiplied, Cubemap& coverage) const {
  mImpl->context.makeCurrent();
  Cubemap rgba;
  gl::readCubeFaces(mImpl->target.id(), 0, mImpl->options.faceSize, CV_32FC4, rgba.faces);
  const int n = mImpl->options.faceSize;
  if (premultiplied.empty() || premultiplied.size() != n || premultiplied.type() != CV_32FC3)
    premultiplied = Cubemap::create(n, CV_32FC3);
  if (coverage.empty() || coverage.size() != n || coverage.type() != CV_32FC1)
    coverage = Cubemap::create(n, CV_32FC1);
  for (int f = 0; f < 6; ++f) {
    cv::Mat out[] = {premultiplied.faces[f], coverage.faces[f]};
    const int pairs[] = {0, 0, 1, 1, 2, 2, 3, 3};
    cv::mixChannels(&rgba.faces[f], 1, out, 2, pairs, 4);
  }
  mImpl->context.checkErrors("GlStitcher::readBack");
}

std::size_t GlStitcher::frames() const { return mImpl->frames; }
const StitchingOptions& GlStitcher::options() const { return mImpl->options; }
const GlTiming& GlStitcher::lastTiming() const { return mImpl->timing; }

}  // namespace geomr
