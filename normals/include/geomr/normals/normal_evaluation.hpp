#pragma once
// Normal-quality evaluation (docs/design.md section 4, `geomr normals-eval`): angular error of
// normal estimation methods against plane normals (real data: robust plane fits on the raw points
// of detected planes) or ground truth (synthetic data), split into plane and structure pixels, and
// temporal stability.
//
// Angles in degrees (reports), normals CV_32FC3 camera frame, depth CV_32FC1 metres (0 invalid).

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geomr/conditioning/depth_conditioner.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/normals/normal_blending.hpp"
#include "geomr/normals/normal_estimation.hpp"
#include "geomr/normals/plane_blended_normals.hpp"
#include "geomr/normals/plane_tracker.hpp"

namespace geomr {

/// Summary statistics of angular errors.
struct AngularErrorStats {
  double meanDeg = 0.0, medianDeg = 0.0, rmsDeg = 0.0, p95Deg = 0.0;
  double within5deg = 0.0;  ///< share of errors below 5 degrees, 0..1
  std::size_t pixels = 0;   ///< 0: no pixel was evaluated (the other fields are then 0)
};

/// Accumulates angular errors (degrees) over many frames in constant memory: sums for mean and
/// RMS, a histogram of 0.01 degree bins for the median and the 95th percentile (exact to 0.01).
class AngularErrorAccumulator {
 public:
  void add(float errorDeg);
  void add(const AngularErrorAccumulator& other);
  AngularErrorStats stats() const;
  /// Counts per 1-degree bin [i, i + 1) for i < bins, the last bin holding everything above.
  std::vector<std::uint64_t> coarseHistogram(int bins) const;

 private:
  static constexpr int kBinsPerDegree = 100;
  std::vector<std::uint64_t> mBins = std::vector<std::uint64_t>(180 * kBinsPerDegree + 1, 0);
  double mSum = 0.0, mSumSq = 0.0;
  std::uint64_t mCount = 0, mWithin5 = 0;
};

/// Angle in degrees between `normals` and `reference` (CV_32FC1), NaN where either is (0, 0, 0)
/// or `mask` (CV_8UC1, may be empty = everywhere) is 0.
cv::Mat angularErrorMap(const cv::Mat& normals, const cv::Mat& reference, const cv::Mat& mask = {});

/// The normal estimation methods the evaluation compares.
enum class EvalMethod {
  Raw,            ///< estimateNormals() on the mapped depth without hole filling or smoothing
  Gif,            ///< estimateNormals() on the conditioned (guided-filtered) depth
  Blended,        ///< Gif blended with tracked planes, angle-weighted
  BlendedRnm,     ///< Gif blended with tracked planes, Reoriented Normal Mapping
  PclCovariance,  ///< pcl::IntegralImageNormalEstimation COVARIANCE_MATRIX
  PclGradient,    ///< pcl::IntegralImageNormalEstimation AVERAGE_3D_GRADIENT
  OpenCvFals,     ///< cv::rgbd::RgbdNormals FALS
  OpenCvSri,      ///< cv::rgbd::RgbdNormals SRI
};
/// "raw", "gif", "blended", "blended_rnm", "pcl_covariance", "pcl_gradient", "opencv_fals",
/// "opencv_sri".
const char* methodName(EvalMethod method);
/// The method of a name; throws InputError listing the names for an unknown one.
EvalMethod parseEvalMethod(const std::string& name);
std::vector<EvalMethod> allEvalMethods();

struct NormalEvaluationOptions {
  std::vector<EvalMethod> methods = allEvalMethods();
  DepthConditionerOptions conditioning;
  NormalEstimationOptions normals;
  PlaneTrackerOptions planes;
  NormalBlendingOptions blending;  ///< `blended` uses it as given (mode AngleWeighted)
  /// Baselines run on the conditioned depth (the input of `gif`) or on the raw mapped depth.
  bool baselinesOnRawDepth = false;
  int baselineWindow = 7;  ///< pixels (PCL smoothing size, OpenCV window)
  /// Real data: raw points of a detected plane within this distance (metres) of the robust fit
  /// are its reference pixels.
  double referenceBand = 0.03;
  /// Temporal correspondences: the reprojected depth must agree within this (metres + share).
  double temporalDepthTolerance = 0.02;
};

/// Ground truth of one frame (synthetic data), in the source's (uncropped) colour pixel grid.
struct NormalGroundTruth {
  cv::Mat normals;      ///< CV_32FC3, camera frame
  cv::Mat planeLabels;  ///< CV_16UC1, > 0 on planar surfaces
};

/// Everything measured on one frame, in the conditioned (cropped) pixel grid.
struct FrameNormalEvaluation {
  std::size_t index = 0;
  cv::Mat planeMask;      ///< CV_8UC1, 255 on plane reference pixels
  cv::Mat structureMask;  ///< CV_8UC1, 255 on structure pixels (ground truth only; else empty)
  cv::Mat color;          ///< CV_8UC3 RGB, cropped
  std::map<EvalMethod, cv::Mat> errorDeg;  ///< CV_32FC1 degrees, NaN where not evaluated
  std::size_t planes = 0;                  ///< detected planes
};

struct MethodEvaluation {
  AngularErrorAccumulator plane, structure;
  double temporalSumDeg = 0.0;
  std::uint64_t temporalPixels = 0;
  double totalMs = 0.0;  ///< normal estimation (+ planes and blending); conditioning excluded
};

/// Runs every method on a sequence and accumulates the statistics. One instance per sequence;
/// frames in order.
class NormalEvaluator {
 public:
  explicit NormalEvaluator(const NormalEvaluationOptions& options = {});

  /// Evaluates one frame. With `groundTruth` both categories are scored against it; without,
  /// plane pixels are scored against robust plane fits of the raw depth. Throws InputError for a
  /// frame without depth or when ground truth comes with some frames only; PreconditionError for
  /// ground truth of the wrong type or size (CV_32FC3 normals, CV_16UC1 labels, both of the
  /// colour intrinsics' size).
  FrameNormalEvaluation addFrame(const RgbdFrame& frame,
                                 const NormalGroundTruth* groundTruth = nullptr);

  std::size_t frames() const { return mFrames; }
  bool hasGroundTruth() const { return mGroundTruth.value_or(false); }
  bool hasPoses() const { return mPoses.value_or(false); }
  const std::map<EvalMethod, MethodEvaluation>& results() const { return mResults; }
  double conditioningMsPerFrame() const { return mFrames ? mConditioningMs / mFrames : 0.0; }
  const NormalEvaluationOptions& options() const { return mOptions; }

 private:
  struct Previous {
    cv::Mat depth;
    std::map<EvalMethod, cv::Mat> normals;
    std::optional<RigidTransform> pose;
    CameraIntrinsics k;
  };
  struct Estimates;  ///< every method's normals of one frame, timed (normal_evaluation.cpp)

  // The stages of addFrame(), in order.
  /// Throws as addFrame() documents.
  void checkFrame(const RgbdFrame& frame, const NormalGroundTruth* groundTruth) const;
  /// The mapped depth without hole filling or smoothing, cropped as the conditioned frame.
  cv::Mat rawDepth(const RgbdFrame& frame, const cv::Rect& crop);
  /// Normals of every method (gif, planes and blended always, for the references).
  Estimates estimate(const ConditionedFrame& c, const cv::Mat& rawDepth);
  /// Angular errors against `reference` on the plane and structure pixels of `out`, into the
  /// statistics and `out.errorDeg`.
  void scoreAngles(const Estimates& e, const cv::Mat& reference, FrameNormalEvaluation& out);
  /// Temporal change of each method's normals against the previous frame; keeps this frame.
  void scoreTemporalChange(const ConditionedFrame& c, const Estimates& e);

  NormalEvaluationOptions mOptions;
  DepthConditioner mConditioner;
  std::optional<DepthConditioner> mRawConditioner;
  PlaneBlendedNormals mBlended;  ///< gif, planes and blended (angle-weighted) normals
  std::map<EvalMethod, MethodEvaluation> mResults;
  std::optional<Previous> mPrevious;
  std::optional<bool> mGroundTruth, mPoses;
  std::size_t mFrames = 0;
  double mConditioningMs = 0.0;
};

/// A heatmap of an error map (degrees) on a fixed colour scale 0..maxDeg (turbo), unevaluated
/// pixels shown as the darkened camera image, with a legend bar labelled in degrees below.
/// Returns CV_8UC3 RGB.
cv::Mat renderErrorHeatmap(const cv::Mat& errorDeg, const cv::Mat& colorRgb, double maxDeg,
                           const std::string& title);

/// A histogram plot (CV_8UC3 RGB) of plane and structure errors in 1-degree bins up to maxDeg,
/// each normalised to its pixel count.
cv::Mat renderErrorHistogram(const AngularErrorAccumulator& plane,
                             const AngularErrorAccumulator* structure, int maxDeg,
                             const std::string& title);

}  // namespace geomr
