#pragma once
// Self-calibration of the depth-to-colour mapping from the frames themselves (docs/design.md
// section 3, "Edge self-calibration"): the depth camera's intrinsics relative to the colour
// camera's and the depth-to-colour rigid transform that best align occluding depth contours with
// colour edges over many frames.

#include <cstddef>
#include <memory>
#include <vector>

#include "geomr/core/camera.hpp"
#include "geomr/core/rgbd_frame.hpp"
#include "geomr/core/rigid_transform.hpp"

namespace geomr {

/// Options of EdgeCalibrator.
struct EdgeCalibrationOptions {
  /// Coarse search (a grid, before the solver): depth focal scale in 1 +- focalScaleRange in
  /// steps of focalScaleStep, translation x and y (metres, colour camera frame) in
  /// +-translationRange in steps of translationStep.
  double focalScaleRange = 0.15;
  double focalScaleStep = 0.02;
  double translationRange = 0.05;
  double translationStep = 0.01;
  /// Refinement: Cauchy loss scale (pixels) on the edge distance of each contour point. Chosen on
  /// 7-Scenes kitchen frames 0-49: at 2 or 3 px the textured carpet's dense edges make a wrong
  /// focal scale with a large vertical shift the better cost (docs/benchmarks.md).
  double lossScalePx = 1.0;
  /// Sigma (pixels) of a Gaussian prior of the depth principal point at the nominal one. Where
  /// the contours of a direction lie at one depth, a principal-point shift and a translation move
  /// them alike; the prior then keeps the principal point and lets the translation explain them.
  /// Weak against the data where the depths differ (the data cost is a mean per point).
  double principalPointPriorPx = 5.0;
  int maxIterations = 100;
  /// The solver runs from this many of the grid's best local minima and keeps the lowest cost.
  int solverStarts = 4;
  /// Contour points used per frame (a regular subsample of the frame's contour pixels).
  int maxPointsPerFrame = 3000;
  /// Refusals (InputError): fewer frames with depth and colour, fewer contour points over all
  /// frames, or contour depths whose 90th / 10th percentile ratio is below minDepthRatio (every
  /// contour at one depth: translation and principal point are then not separable).
  int minFrames = 2;
  int minContourPoints = 2000;
  double minDepthRatio = 1.15;

  void validate() const;  ///< throws PreconditionError naming the field
};

/// What the calibration did.
struct EdgeCalibrationStats {
  std::size_t frames = 0;         ///< frames added
  std::size_t contourPoints = 0;  ///< contour points in the cost (after subsampling)
  int gridEvaluations = 0;
  int solverStarts = 0;      ///< solver runs (grid minima refined)
  int solverIterations = 0;  ///< of the kept run
  bool converged = false;    ///< the kept run reported convergence
  double initialCost = 0.0;  ///< robust cost (mean per point) at the kept run's start
  double finalCost = 0.0;    ///< robust cost (mean per point) after the kept run
  double focalScale = 1.0;   ///< estimated depth focal / nominal depth focal
  double rollRadians = 0.0;  ///< rotation about the colour camera's optical axis
};

/// The calibrated mapping and its alignment before and after.
struct EdgeCalibration {
  CameraIntrinsics depthIntrinsics;  ///< estimated (distortion kept from the nominal camera)
  CameraIntrinsics colorIntrinsics;  ///< the nominal colour camera (the reference, unchanged)
  RigidTransform depthToColor;       ///< estimated, depth-camera points to colour-camera points
  /// The edge-alignment measure (edge_alignment.hpp) of the depth mapped into colour, mean over
  /// the frames with contours: with the nominal mapping, with the estimated one (pixels).
  double alignmentBeforePx = 0.0;
  double alignmentAfterPx = 0.0;
  EdgeCalibrationStats stats;
};

/// Estimates the depth camera's focal scale and principal point relative to the colour camera,
/// and the depth-to-colour transform, by minimising a robust cost (Cauchy) of the colour-edge
/// distance (edge_alignment.hpp's map, bilinearly sampled) at the occluding depth contours
/// projected into colour, over all frames added: a coarse grid search over focal scale and
/// translation from the nominal mapping, then Ceres (Levenberg-Marquardt).
///
/// The colour camera is the reference: its intrinsics are trusted. Estimated: focal scale (one for
/// fx and fy), principal point, roll and translation x, y. Fixed at the nominal mapping, because
/// edges do not constrain them: translation along the optical axis (it acts as a depth-dependent
/// focal scale, nearly interchangeable with the focal scale over a scene's depth range), and
/// pitch and yaw (the same image shift as the principal point to first order).
///
/// All frames must share the nominal intrinsics and depthToColor of the first one.
class EdgeCalibrator {
 public:
  /// Throws PreconditionError for invalid options.
  explicit EdgeCalibrator(const EdgeCalibrationOptions& options = {});
  ~EdgeCalibrator();
  EdgeCalibrator(EdgeCalibrator&&) noexcept;
  EdgeCalibrator& operator=(EdgeCalibrator&&) noexcept;

  /// Keeps the frame's depth, its contour points and its colour-edge distances. Frames
  /// without depth or colour are ignored. Throws InputError when its intrinsics or depthToColor
  /// differ from the first frame's, or are invalid; PreconditionError for images out of
  /// RgbdFrame's layout.
  void addFrame(const RgbdFrame& frame);
  std::size_t frames() const;

  /// Runs the search and the solver. Throws InputError when the frames do not constrain the
  /// mapping (EdgeCalibrationOptions' refusals), naming what was found and expected.
  EdgeCalibration calibrate() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

/// EdgeCalibrator over `frames`.
EdgeCalibration calibrateDepthToColor(const std::vector<RgbdFrame>& frames,
                                      const EdgeCalibrationOptions& options = {});

}  // namespace geomr
