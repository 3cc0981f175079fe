#include "geomr/environment/environment_estimator.hpp"

#include <chrono>

#include "geomr/reconstruction/error.hpp"

namespace geomr {

namespace {

/// R^T of a camera-to-world rotation: maps world directions into the camera frame.
cv::Matx33f worldToCamera(const RigidTransform& pose) {
  const Eigen::Matrix3d& r = pose.rotation();
  cv::Matx33f m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = static_cast<float>(r(j, i));
  return m;
}

}  // namespace

EnvironmentMethod parseEnvironmentMethod(const std::string& name) {
  if (name == "single") return EnvironmentMethod::SingleImage;
  if (name == "lut") return EnvironmentMethod::Lut;
  if (name == "stitch") return EnvironmentMethod::Stitch;
  if (name == "stitch+lut") return EnvironmentMethod::StitchLut;
  throw InputError("environment method '" + name + "': expected single, lut, stitch or stitch+lut");
}

const char* toString(EnvironmentMethod m) {
  switch (m) {
    case EnvironmentMethod::SingleImage:
      return "single";
    case EnvironmentMethod::Lut:
      return "lut";
    case EnvironmentMethod::Stitch:
      return "stitch";
    default:
      return "stitch+lut";
  }
}

void EnvironmentOptions::validate() const {
  camera.validate();
  StitchingOptions s = stitching;
  s.faceSize = faceSize;
  s.validate();
  SingleImageOptions single;
  single.faceSize = faceSize;
  single.centreFraction = centreFraction;
  single.validate();
}

EnvironmentEstimator::EnvironmentEstimator(const EnvironmentOptions& options) : mOptions(options) {
  mOptions.validate();
  mOptions.stitching.faceSize = mOptions.faceSize;
  if (mOptions.method == EnvironmentMethod::Stitch ||
      mOptions.method == EnvironmentMethod::StitchLut) {
    mStitcher = std::make_unique<Stitcher>(mOptions.stitching);
  }
}

EnvironmentEstimator::~EnvironmentEstimator() = default;

const LookupTexture& EnvironmentEstimator::lutFor(cv::Size imageSize) {
  if (!mLut || mLut->imageSize() != imageSize) {
    SingleImageOptions o;
    o.faceSize = mOptions.faceSize;
    o.centreFraction = mOptions.centreFraction;
    mLut = std::make_unique<LookupTexture>(
        LookupTexture::loadOrBuild(imageSize, o, mOptions.lutCacheDir, &mLutFromCache));
  }
  return *mLut;
}

void EnvironmentEstimator::add(const cv::Mat& color, const CameraIntrinsics& k,
                               const std::optional<RigidTransform>& pose) {
  const auto start = std::chrono::steady_clock::now();
  const EnvironmentMethod m = mOptions.method;
  if (!pose && (m == EnvironmentMethod::Stitch || m == EnvironmentMethod::StitchLut)) {
    throw InputError(std::string("environment method '") + toString(m) +
                     "' needs camera poses; this frame has none");
  }
  const cv::Mat hdr = inverseToneMap(color, mOptions.camera);
  if (m != EnvironmentMethod::Stitch) {
    Cubemap camera;
    if (m == EnvironmentMethod::SingleImage) {
      SingleImageOptions o;
      o.faceSize = mOptions.faceSize;
      o.centreFraction = mOptions.centreFraction;
      camera = estimateSingleImage(hdr, o);
    } else {
      lutFor(hdr.size()).apply(hdr, camera);
    }
    mLatest = std::move(camera);
    mLatestPose = pose;
  }
  if (mStitcher) mStitcher->add(hdr, k, *pose);
  ++mFrames;
  mTotalMs +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

void EnvironmentEstimator::add(const RgbdFrame& frame) {
  add(frame.color, frame.colorIntrinsics, frame.cameraToWorld);
}

Cubemap EnvironmentEstimator::environment() const {
  if (mFrames == 0) return Cubemap::create(mOptions.faceSize);
  if (mOptions.method == EnvironmentMethod::Stitch) return mStitcher->radiance();
  const Cubemap world = mLatestPose ? rotateCubemap(mLatest, worldToCamera(*mLatestPose)) : mLatest;
  return mOptions.method == EnvironmentMethod::StitchLut ? mStitcher->composite(world) : world;
}

Cubemap EnvironmentEstimator::coverage() const {
  if (mStitcher) return mStitcher->coverage().clone();
  return Cubemap::create(mOptions.faceSize, CV_32FC1, cv::Scalar::all(mFrames ? 1.0 : 0.0));
}

double EnvironmentEstimator::meanMillisecondsPerFrame() const {
  return mFrames ? mTotalMs / mFrames : 0.0;
}

}  // namespace geomr
