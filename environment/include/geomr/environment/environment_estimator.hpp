#pragma once
// One front end over the environment methods of docs/design.md section 9 (1-4 and their
// combinations), as `geomr env` and the renderer use them: camera frames in, a world-frame HDR cube
// map out.

#include <memory>
#include <optional>
#include <string>

#include <opencv2/core/mat.hpp>

#include "geomr/core/rgbd_frame.hpp"
#include "geomr/environment/lookup_texture.hpp"
#include "geomr/environment/single_image.hpp"
#include "geomr/environment/stitching.hpp"
#include "geomr/lighting/camera_response.hpp"
#include "geomr/lighting/cubemap.hpp"

namespace geomr {

class Inpainter;  // inpainting.hpp; kept out of this header (OpenCV DNN behind it)
class GlContext;
class GlLookupTexture;
class GlStitcher;
struct GlTiming;

/// Where the LUT and stitching run. The single-image method always runs on the CPU (it is the
/// reference the LUT reproduces); so do the network of stitch+nn and the rotation to the world.
enum class EnvironmentBackend {
  Cpu,  ///< LookupTexture, Stitcher
  Gl,   ///< GlLookupTexture (RG32F), GlStitcher; needs a GlContext
};

/// "cpu" or "gl"; throws InputError for anything else.
EnvironmentBackend parseEnvironmentBackend(const std::string& name);
const char* toString(EnvironmentBackend backend);

enum class EnvironmentMethod {
  SingleImage,  ///< 9.1, latest frame only
  Lut,          ///< 9.2, latest frame only
  Stitch,       ///< 9.3, all frames; needs poses; unseen texels stay black
  StitchLut,    ///< 9.3 with the LUT of the latest frame filling what stitching has not seen
  StitchNn,     ///< 9.4: 9.3 alpha-blended over the neural completion of the stitched panorama
};

/// "single", "lut", "stitch", "stitch+lut", "stitch+nn"; throws InputError for anything else.
EnvironmentMethod parseEnvironmentMethod(const std::string& name);
const char* toString(EnvironmentMethod method);

struct EnvironmentOptions {
  EnvironmentMethod method = EnvironmentMethod::StitchLut;
  int faceSize = 256;           ///< output face size; also the single-image / LUT face size
  CameraResponse camera;        ///< linearises the camera images (lighting/camera_response.hpp)
  StitchingOptions stitching;   ///< its faceSize is replaced by faceSize
  double centreFraction = 0.0;  ///< SingleImageOptions::centreFraction
  std::string lutCacheDir;      ///< where LUT files are kept (empty: not cached)
  /// stitch+nn: the ONNX inpainting model (Inpainter), loaded by the constructor.
  /// Required for that method (`geomr env` passes the bundled data/models/inpainting.onnx).
  std::string inpaintModel;
  /// stitch+nn: run the network only when at least nnEvery frames were added since the last
  /// completion; environment() reuses the last completion in between (>= 1).
  int nnEvery = 1;
  EnvironmentBackend backend = EnvironmentBackend::Cpu;
  /// Throws PreconditionError for invalid settings.
  void validate() const;
};

class EnvironmentEstimator {
 public:
  /// `context`: required (and used) for EnvironmentBackend::Gl, where its absence is a
  /// PreconditionError; it must outlive the estimator.
  explicit EnvironmentEstimator(const EnvironmentOptions& options, GlContext* context = nullptr);
  ~EnvironmentEstimator();

  /// Adds one camera image (CV_8UC3 RGB, sRGB) with its intrinsics and pose (camera-to-world;
  /// required by the stitching methods, optional otherwise: without one the camera frame is the
  /// world frame). Throws InputError when a stitching method gets no pose.
  void add(const cv::Mat& colorRgb8, const CameraIntrinsics& intrinsics,
           const std::optional<RigidTransform>& cameraToWorld);
  /// The frame's colour image at the colour camera's pose (RgbdFrame::colorCameraToWorld()).
  void add(const RgbdFrame& frame);

  /// The current estimate: world-frame linear radiance, CV_32FC3, faceSize texels per face.
  /// For single, lut and stitch+lut the latest frame's camera-frame cube map is rotated into the
  /// world frame here, not in add() (a shader would sample it with the rotated direction instead).
  /// For stitch+nn the network runs here (at most every nnEvery frames, docs/design.md
  /// section 9.4): the stitched panorama (4N x 2N) with known = coverage > 0.01 is completed by the
  /// Inpainter, and the result is premultiplied + (1 - coverage) * completion, i.e. alpha *
  /// stitched + (1 - alpha) * completed: equal to stitch where the coverage is 1, no seam at the
  /// coverage border. That caches the completion, so environment() is then not safe to call from
  /// several threads.
  Cubemap environment() const;
  /// What the camera has seen, CV_32FC1 in [0, 1]: the stitching alpha, or 1 everywhere for
  /// single / lut (which fill every texel by construction).
  Cubemap coverage() const;
  std::size_t frames() const { return mFrames; }
  /// What became of the LUT's cache file (lut and stitch+lut, after the first frame of each image
  /// size): loaded, or built, or rebuilt because it was damaged (LutCacheStatus::damage).
  const LutCacheStatus& lutCache() const { return mLutCache; }
  /// Mean time of add() per frame (inverse tone mapping + the method; not image decoding, not
  /// environment(), so not the network of stitch+nn), milliseconds.
  double meanMillisecondsPerFrame() const;
  /// GL backend: mean GPU time per frame of the LUT and stitching draws (GL_TIME_ELAPSED; the
  /// image uploads not included; frames with an invalid query result skipped), milliseconds; 0
  /// for the CPU backend.
  double meanGpuMillisecondsPerFrame() const;
  /// GL backend: mean wall time per frame of the same draws up to glFinish, milliseconds (on
  /// llvmpipe the query covers only the binning of a draw, so this is the real cost there).
  double meanGlDrawWallMillisecondsPerFrame() const;

 private:
  const LookupTexture& lutFor(cv::Size imageSize);
  Cubemap completeStitched() const;
  /// The stitched colour and coverage of either backend (GL: read back once per new frame).
  const Cubemap& stitchedColor() const;
  const Cubemap& stitchedCoverage() const;
  void readStitched() const;

  EnvironmentOptions mOptions;
  std::unique_ptr<Stitcher> mStitcher;
  std::unique_ptr<LookupTexture> mLut;
  std::unique_ptr<Inpainter> mInpainter;  // stitch+nn
  GlContext* mContext = nullptr;
  std::unique_ptr<GlLookupTexture> mGlLut;  // GL backend
  std::unique_ptr<GlStitcher> mGlStitcher;  // GL backend, stitching methods
  mutable Cubemap mGlColor, mGlCoverage;    // GL backend: the stitched maps read back
  mutable std::size_t mGlReadAt = 0;        // frames() at the last read-back
  void addGpuTime(const GlTiming& timing);
  double mGpuMs = 0.0;  // GL backend: GL_TIME_ELAPSED of the draws, summed over valid results
  std::size_t mGpuTimed = 0;
  double mGlDrawWallMs = 0.0;
  mutable Cubemap mCompletion;           // stitch+nn: the last completion (world frame)
  mutable std::size_t mCompletedAt = 0;  // stitch+nn: frames() at mCompletion (0: none yet)
  Cubemap mLatest;  // single / lut / stitch+lut: camera-frame cube map of the latest frame
  std::optional<RigidTransform> mLatestPose;
  std::size_t mFrames = 0;
  LutCacheStatus mLutCache;
  double mTotalMs = 0.0;
};

}  // namespace geomr
