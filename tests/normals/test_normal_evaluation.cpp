// Error statistics, error maps and the evaluator on the synthetic test bed.

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "geomr/core/error.hpp"
#include "geomr/normals/normal_evaluation.hpp"
#include "geomr/sources/synthetic_source.hpp"

namespace geomr {
namespace {

TEST(AngularErrorAccumulator, MatchesDirectStatistics) {
  std::mt19937 rng(3);
  std::gamma_distribution<float> gamma(2.0f, 1.5f);
  std::vector<float> e;
  AngularErrorAccumulator acc, a, b;
  for (int i = 0; i < 20001; ++i) {
    e.push_back(std::min(gamma(rng), 179.0f));
    acc.add(e.back());
    (i % 2 ? a : b).add(e.back());
  }
  acc.add(std::numeric_limits<float>::quiet_NaN());  // ignored
  a.add(b);
  std::vector<float> sorted = e;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0, sq = 0;
  for (float x : e) sum += x, sq += double(x) * x;
  const AngularErrorStats s = acc.stats();
  EXPECT_EQ(s.pixels, e.size());
  EXPECT_NEAR(s.meanDeg, sum / e.size(), 1e-6);
  EXPECT_NEAR(s.rmsDeg, std::sqrt(sq / e.size()), 1e-6);
  EXPECT_NEAR(s.medianDeg, sorted[e.size() / 2], 0.01);
  EXPECT_NEAR(s.p95Deg, sorted[static_cast<std::size_t>(0.95 * e.size())], 0.01);
  const double within = std::count_if(e.begin(), e.end(), [](float x) { return x < 5.0f; });
  EXPECT_NEAR(s.within5deg, within / e.size(), 1e-12);
  EXPECT_NEAR(a.stats().meanDeg, s.meanDeg, 1e-9);
  EXPECT_EQ(AngularErrorAccumulator().stats().pixels, 0u);
}

TEST(AngularErrorMap, AnglesOfKnownNormals) {
  cv::Mat n(1, 3, CV_32FC3), r(1, 3, CV_32FC3, cv::Scalar(0, 0, -1));
  const double a = 30.0 * 3.14159265358979323846 / 180.0;
  n.at<cv::Vec3f>(0, 0) = cv::Vec3f(0, 0, -1);
  n.at<cv::Vec3f>(0, 1) = cv::Vec3f(float(std::sin(a)), 0, float(-std::cos(a)));
  n.at<cv::Vec3f>(0, 2) = cv::Vec3f(0, 0, 0);
  const cv::Mat e = angularErrorMap(n, r);
  EXPECT_NEAR(e.at<float>(0, 0), 0.0f, 1e-5);
  EXPECT_NEAR(e.at<float>(0, 1), 30.0f, 1e-4);
  EXPECT_TRUE(std::isnan(e.at<float>(0, 2)));
  cv::Mat mask(1, 3, CV_8UC1, cv::Scalar(0));
  EXPECT_TRUE(std::isnan(angularErrorMap(n, r, mask).at<float>(0, 1)));
  EXPECT_THROW(angularErrorMap(n, cv::Mat(1, 2, CV_32FC3)), PreconditionError);
  EXPECT_THROW(parseEvalMethod("sobel"), InputError);
  EXPECT_EQ(parseEvalMethod("blended_rnm"), EvalMethod::BlendedRnm);
}

/// Three frames of the synthetic table scene at 640 x 480 (the test bed's resolution: the
/// quality goals are stated there), the camera moving 0.2 m sideways on its arc, through the
/// evaluator.
std::map<EvalMethod, MethodEvaluation> evaluateSynthetic(bool noise) {
  SyntheticSourceOptions s;
  s.frames = 3;
  s.seed = 5;
  s.noise.enabled = noise;
  s.sweepDeg = 2.0 * std::asin(0.1 / s.distance) * 180.0 / 3.14159265358979323846;
  SyntheticSource source(s);
  NormalEvaluationOptions o;
  o.methods = {EvalMethod::Raw, EvalMethod::Gif, EvalMethod::Blended, EvalMethod::PclGradient};
  NormalEvaluator evaluator(o);
  for (std::size_t i = 0; i < 3; ++i) {
    const RgbdFrame frame = source.read(i);
    const SyntheticGroundTruth truth = source.groundTruth(i);
    const NormalGroundTruth gt{truth.normals, truth.planeLabels};
    const FrameNormalEvaluation e = evaluator.addFrame(frame, &gt);
    EXPECT_GT(e.planes, 1u);
    EXPECT_GT(cv::countNonZero(e.structureMask), 500);
  }
  EXPECT_TRUE(evaluator.hasGroundTruth());
  EXPECT_TRUE(evaluator.hasPoses());
  return evaluator.results();
}

TEST(NormalEvaluator, ExactDepthGivesSmallErrorsAndBlendingHelpsOnNoise) {
  const auto exact = evaluateSynthetic(false);
  // Exact depth: away from edges the normals are exact; the medians are near zero.
  EXPECT_LT(exact.at(EvalMethod::Gif).plane.stats().medianDeg, 0.1);
  EXPECT_LT(exact.at(EvalMethod::Blended).plane.stats().medianDeg, 0.1);
  const auto noisy = evaluateSynthetic(true);
  const AngularErrorStats gif = noisy.at(EvalMethod::Gif).plane.stats();
  const AngularErrorStats blended = noisy.at(EvalMethod::Blended).plane.stats();
  const AngularErrorStats raw = noisy.at(EvalMethod::Raw).plane.stats();
  std::cout << "[eval] plane mean raw " << raw.meanDeg << " gif " << gif.meanDeg << " blended "
            << blended.meanDeg << " deg; structure gif "
            << noisy.at(EvalMethod::Gif).structure.stats().meanDeg << " blended "
            << noisy.at(EvalMethod::Blended).structure.stats().meanDeg << "\n";
  EXPECT_LT(blended.medianDeg, 0.5 * gif.medianDeg);
  EXPECT_LT(blended.meanDeg, gif.meanDeg);
  // Blending must not flatten real shape.
  EXPECT_LT(noisy.at(EvalMethod::Blended).structure.stats().meanDeg,
            noisy.at(EvalMethod::Gif).structure.stats().meanDeg + 0.5);
  // Temporal change of a static surface point's normal: blending stabilises it.
  const auto temporal = [&](EvalMethod m) {
    return noisy.at(m).temporalSumDeg / double(noisy.at(m).temporalPixels);
  };
  EXPECT_LT(temporal(EvalMethod::Blended), temporal(EvalMethod::Gif));
}

TEST(NormalEvaluator, FrameWithoutDepthIsRefused) {
  NormalEvaluator evaluator;
  RgbdFrame frame;
  frame.color = cv::Mat(8, 8, CV_8UC3);
  EXPECT_THROW(evaluator.addFrame(frame), InputError);
}

}  // namespace
}  // namespace geomr
