#include "geomr/environment/environment_estimator.hpp"

#include <cmath>
#include <cstdint>

#include "geomr/core/error.hpp"
#include "geomr/core/stopwatch.hpp"
#include "geomr/environment/gl_environment.hpp"
#include "geomr/environment/inpainting.hpp"

namespace geomr {

namespace {

bool stitches(EnvironmentMethod m) {
  return m == EnvironmentMethod::Stitch || m == EnvironmentMethod::StitchLut ||
         m == EnvironmentMethod::StitchNn;
}

/// stitch+nn: a stitched texel counts as known to the network above this coverage.
constexpr float kKnownCoverage = 0.01f;

}  // namespace

EnvironmentMethod parseEnvironmentMethod(const std::string& name) {
  if (name == "single") return EnvironmentMethod::SingleImage;
  if (name == "lut") return EnvironmentMethod::Lut;
  if (name == "stitch") return EnvironmentMethod::Stitch;
  if (name == "stitch+lut") return EnvironmentMethod::StitchLut;
  if (name == "stitch+nn") return EnvironmentMethod::StitchNn;
  throw InputError("environment method '" + name +
                   "': expected single, lut, stitch, stitch+lut or stitch+nn");
}

const char* toString(EnvironmentMethod m) {
  switch (m) {
    case EnvironmentMethod::SingleImage:
      return "single";
    case EnvironmentMethod::Lut:
      return "lut";
    case EnvironmentMethod::Stitch:
      return "stitch";
    case EnvironmentMethod::StitchNn:
      return "stitch+nn";
    default:
      return "stitch+lut";
  }
}

EnvironmentBackend parseEnvironmentBackend(const std::string& name) {
  if (name == "cpu") return EnvironmentBackend::Cpu;
  if (name == "gl") return EnvironmentBackend::Gl;
  throw InputError("environment backend '" + name + "': expected cpu or gl");
}

const char* toString(EnvironmentBackend b) { return b == EnvironmentBackend::Gl ? "gl" : "cpu"; }

void EnvironmentOptions::validate() const {
  camera.validate();
  StitchingOptions s = stitching;
  s.faceSize = faceSize;
  s.validate();
  SingleImageOptions single;
  single.faceSize = faceSize;
  single.centreFraction = centreFraction;
  single.validate();
  if (nnEvery < 1) throw PreconditionError("EnvironmentOptions::nnEvery must be >= 1");
}

EnvironmentEstimator::EnvironmentEstimator(const EnvironmentOptions& options, GlContext* context)
    : mOptions(options), mContext(context) {
  mOptions.validate();
  mOptions.stitching.faceSize = mOptions.faceSize;
  const bool gl = mOptions.backend == EnvironmentBackend::Gl;
  if (gl && !mContext) {
    throw PreconditionError("EnvironmentEstimator: the GL backend needs a GlContext");
  }
  if (stitches(mOptions.method)) {
    if (gl) {
      mGlStitcher = std::make_unique<GlStitcher>(*mContext, mOptions.stitching);
    } else {
      mStitcher = std::make_unique<Stitcher>(mOptions.stitching);
    }
  }
  if (mOptions.method == EnvironmentMethod::StitchNn) {
    mInpainter = std::make_unique<Inpainter>(mOptions.inpaintModel);
  }
}

EnvironmentEstimator::~EnvironmentEstimator() = default;

const LookupTexture& EnvironmentEstimator::lutFor(cv::Size imageSize) {
  if (!mLut || mLut->imageSize() != imageSize) {
    SingleImageOptions o;
    o.faceSize = mOptions.faceSize;
    o.centreFraction = mOptions.centreFraction;
    mLut = std::make_unique<LookupTexture>(
        LookupTexture::loadOrBuild(imageSize, o, mOptions.lutCacheDir, &mLutCache));
    if (mOptions.backend == EnvironmentBackend::Gl) {
      mGlLut = std::make_unique<GlLookupTexture>(*mContext, *mLut, LutFormat::Rg32f);
    }
  }
  return *mLut;
}

void EnvironmentEstimator::add(const cv::Mat& color, const CameraIntrinsics& k,
                               const std::optional<RigidTransform>& pose) {
  const Stopwatch stopwatch;
  const EnvironmentMethod m = mOptions.method;
  if (!pose && stitches(m)) {
    throw InputError(std::string("environment method '") + toString(m) +
                     "' needs camera poses; this frame has none");
  }
  const cv::Mat hdr = srgb8ToRadiance(color, mOptions.camera);
  if (m == EnvironmentMethod::SingleImage || m == EnvironmentMethod::Lut ||
      m == EnvironmentMethod::StitchLut) {
    Cubemap camera;
    if (m == EnvironmentMethod::SingleImage) {
      SingleImageOptions o;
      o.faceSize = mOptions.faceSize;
      o.centreFraction = mOptions.centreFraction;
      camera = estimateSingleImage(hdr, o);
    } else if (mOptions.backend == EnvironmentBackend::Gl) {
      lutFor(hdr.size());
      mGlLut->apply(hdr, camera);
      addGpuTime(mGlLut->lastTiming());
    } else {
      lutFor(hdr.size()).apply(hdr, camera);
    }
    mLatest = std::move(camera);
    mLatestPose = pose;
  }
  if (mStitcher) mStitcher->add(hdr, k, *pose);
  if (mGlStitcher) {
    mGlStitcher->add(hdr, k, *pose);
    addGpuTime(mGlStitcher->lastTiming());
  }
  ++mFrames;
  mTotalMs += stopwatch.elapsedMs();
}

void EnvironmentEstimator::add(const RgbdFrame& frame) {
  add(frame.color, frame.colorIntrinsics, frame.colorCameraToWorld());
}

Cubemap EnvironmentEstimator::environment() const {
  if (mFrames == 0) return Cubemap::create(mOptions.faceSize);
  if (mOptions.method == EnvironmentMethod::Stitch) {
    return stitchedRadiance(stitchedColor(), stitchedCoverage());
  }
  if (mOptions.method == EnvironmentMethod::StitchNn) {
    if (mCompletedAt == 0 || mFrames - mCompletedAt >= std::size_t(mOptions.nnEvery)) {
      mCompletion = completeStitched();
      mCompletedAt = mFrames;
    }
    // premultiplied + (1 - alpha) * completion = alpha * stitched + (1 - alpha) * completion.
    return compositeStitched(stitchedColor(), stitchedCoverage(), mCompletion);
  }
  // R^T of the camera-to-world rotation maps world directions into the camera frame.
  const Cubemap world =
      mLatestPose ? rotateCubemap(mLatest, mLatestPose->rotation().transpose().cast<float>())
                  : mLatest;
  return mOptions.method == EnvironmentMethod::StitchLut
             ? compositeStitched(stitchedColor(), stitchedCoverage(), world)
             : world;
}

void EnvironmentEstimator::readStitched() const {
  if (mGlStitcher && (mGlReadAt != mFrames || mGlColor.empty())) {
    mGlStitcher->readBack(mGlColor, mGlCoverage);
    mGlReadAt = mFrames;
  }
}

const Cubemap& EnvironmentEstimator::stitchedColor() const {
  if (mStitcher) return mStitcher->premultiplied();
  readStitched();
  return mGlColor;
}

const Cubemap& EnvironmentEstimator::stitchedCoverage() const {
  if (mStitcher) return mStitcher->coverage();
  readStitched();
  return mGlCoverage;
}

Cubemap EnvironmentEstimator::completeStitched() const {
  // The stitched panorama at about the cube's resolution (4N x 2N): premultiplied colour and
  // coverage are resampled separately and divided, so the bilinear taps at the coverage border do
  // not mix unseen black into the known radiance.
  const int n = mOptions.faceSize, width = 4 * n;
  const cv::Mat colour = cubemapToEquirect(stitchedColor(), width);
  const cv::Mat alpha = cubemapToEquirect(stitchedCoverage(), width);
  cv::Mat pano(colour.size(), CV_32FC3, cv::Scalar::all(0));
  cv::Mat known(colour.size(), CV_8UC1, cv::Scalar::all(0));
  for (int v = 0; v < pano.rows; ++v)
    for (int u = 0; u < pano.cols; ++u) {
      const float a = alpha.at<float>(v, u);
      if (a > kKnownCoverage) {
        pano.at<cv::Vec3f>(v, u) = colour.at<cv::Vec3f>(v, u) / a;
        known.at<std::uint8_t>(v, u) = 255;
      }
    }
  return equirectToCubemap(mInpainter->complete(pano, known), n);
}

Cubemap EnvironmentEstimator::coverage() const {
  if (mStitcher || mGlStitcher) return stitchedCoverage().clone();
  return Cubemap::create(mOptions.faceSize, CV_32FC1, cv::Scalar::all(mFrames ? 1.0 : 0.0));
}

double EnvironmentEstimator::meanMillisecondsPerFrame() const {
  return mFrames ? mTotalMs / mFrames : 0.0;
}

void EnvironmentEstimator::addGpuTime(const GlTiming& t) {
  mGlDrawWallMs += t.drawWallMs;
  if (std::isnan(t.drawGpuMs)) return;  // an invalid query result (gl_timing.hpp)
  mGpuMs += t.drawGpuMs;
  ++mGpuTimed;
}

double EnvironmentEstimator::meanGlDrawWallMillisecondsPerFrame() const {
  return mFrames ? mGlDrawWallMs / static_cast<double>(mFrames) : 0.0;
}

double EnvironmentEstimator::meanGpuMillisecondsPerFrame() const {
  return mGpuTimed ? mGpuMs / static_cast<double>(mGpuTimed) : 0.0;
}

}  // namespace geomr
