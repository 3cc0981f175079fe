#pragma once
// The ambient-occlusion pass of the renderer (private to lighting/): ground-truth-based ambient
// occlusion (GTAO, Jimenez et al. 2016) over the differential G-Buffer, docs/design.md section 7.
//
// Two occlusion terms per pixel, so that the lighting pass can apply the differential rule:
//   x: AO of both worlds: the real surfaces after manipulation and the virtual objects;
//   y: AO of the real geometry alone, the original depth and normals.
// Virtual surfaces take x. Real surfaces take the ratio x / y (as the shadow ratio): the camera
// image already shows the occlusion of real geometry by real geometry, so only the change the
// virtual world makes is applied, and x / y is exactly 1 wherever no virtual object or
// manipulation is within the radius.
//
// Steps (one method each): the samples (real depths after and before manipulation, and the
// virtual objects' depth extent, nearest and farthest surface per pixel, so a floating object
// occludes as a solid, not as a heightfield; ao_extent.frag), the horizon search at the AO
// resolution (gtao.frag), the depth-aware upsample to full resolution (ao_upsample.frag), which
// also writes GB3.a.

#include <memory>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/gbuffer/gbuffer_textures.hpp"
#include "geomr/gl/gl.hpp"
#include "geomr/lighting/renderer.hpp"

namespace geomr {

namespace gl {
class MeshCache;
}  // namespace gl

class AmbientOcclusion {
 public:
  /// `k`, `clip`: the G-Buffer's camera; `meshes`: the GPU meshes the G-Buffer draws. Needs a
  /// current GlContext. When `options.enabled` is false only texture() exists (both terms 1).
  AmbientOcclusion(const CameraIntrinsics& k, const ClipRange& clip,
                   const AmbientOcclusionOptions& options, std::shared_ptr<gl::MeshCache> meshes);

  /// Both terms for the last fill of `gbuffer`, into texture() and GB3.a. `draws`: the virtual
  /// objects of that fill; `realDepthOriginal` (R32F, metres) and `realNormalOriginal` (RGB32F,
  /// camera frame): the real surfaces before manipulation, in the G-Buffer's pixel grid.
  void render(const GBuffer& gbuffer, const std::vector<VirtualDraw>& draws,
              GLuint realDepthOriginal, GLuint realNormalOriginal);

  /// RG16F at full resolution: x = AO of both worlds, y = AO of the real geometry; 1 =
  /// unoccluded, (1, 1) on empty pixels and before the first render().
  GLuint texture() const { return mAo.id(); }

  /// The AO the lighting pass applies to the ambient terms (RenderOutput::ao), CV_32FC1: x on
  /// virtual surfaces, x / y on real ones (above 1 where a manipulation removes real
  /// occlusion), 1 on empty pixels. `materialId`: GBufferImages::materialId of the same frame.
  cv::Mat appliedAo(const cv::Mat& materialId) const;

 private:
  void gatherSamples(const GBuffer& gbuffer, const std::vector<VirtualDraw>& draws,
                     GLuint realDepthOriginal);
  void horizonSearch(const GBuffer& gbuffer, GLuint realNormalOriginal);
  void upsample(const GBuffer& gbuffer);

  AmbientOcclusionOptions mOptions;
  std::shared_ptr<gl::MeshCache> mMeshes;
  Eigen::Matrix4f mClipFromCamera;
  int mWidth, mHeight, mScale, mLowWidth, mLowHeight;
  gl::Texture mAo, mLowAo, mSamples;
  gl::Framebuffer mSamplesFbo, mLowFbo, mUpsampleFbo;
  GLuint mUpsampleGb3 = 0;  ///< the GB3 texture mUpsampleFbo writes into
  gl::Program mRealDepthProgram, mExtentProgram, mGtaoProgram, mUpsampleProgram;
  gl::VertexArray mEmptyVao;
};

}  // namespace geomr
