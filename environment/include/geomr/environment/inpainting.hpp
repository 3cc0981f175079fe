#pragma once
// Neural completion of equirectangular environment panoramas (docs/design.md section 9.4): what the
// camera has not seen is filled by a context-encoder style network (tools/train_inpainting/, model
// card data/models/inpainting.md), run in-process through OpenCV's DNN module.
//
// Panoramas follow docs/design.md section 1: W x H with W = 2H, column u has longitude
// phi = 2 pi (u + 0.5) / W - pi, row v elevation theta = pi/2 - pi (v + 0.5) / H (top row up).
// Pixels are linear HDR radiance, RGB channel order, CV_32FC3. Masks are CV_8UC1, 255 (any
// non-zero value) where the panorama is known, 0 in holes.
//
// Use from `geomr env --method stitch+nn` (docs/design.md section 9.4): keep one Inpainter for the
// run; every K frames call complete(stitchedPanorama, coverage > 0) and alpha-blend the stitched
// panorama over the result with the stitching alpha: out = a * stitched + (1 - a) * completed.
// Known pixels of `completed` equal the input, so the blend shows no seam.

#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

namespace geomr {

/// The network's fixed panorama size (pixels).
constexpr int kNetworkWidth = 256;
constexpr int kNetworkHeight = 128;

/// The value mapping the network was trained in (tools/train_inpainting/panorama_data.py).
/// With L the Rec. 709 luminance of linear RGB (luminance709, core/colour.hpp):
///   exposure s = kExposureTarget / exp(mean over known pixels of ln(max(L, kLuminanceFloor)))
///   tone     t = clamp(ln(1 + s x) / ln(1 + kToneRange), 0, 1)   per channel
/// so the geometric-mean luminance of the known part maps to t = 0.34, and radiance above
/// 355 times it clips (the sun is beyond what the network fills in).
struct ToneMapping {
  static constexpr float kExposureTarget = 18.f;
  static constexpr float kToneRange = 6400.f;
  static constexpr float kLuminanceFloor = 1e-4f;

  /// s for `panorama` (CV_32FC3 linear RGB) over the pixels where `known` (CV_8UC1) is non-zero.
  /// Non-finite known pixels are skipped. With no usable known pixel, s = kExposureTarget / 0.18
  /// (a fill at mid-grey 0.18).
  static float exposureScale(const cv::Mat& panorama, const cv::Mat& known);
  /// t in [0, 1] (CV_32FC3) of linear radiance `x` (CV_32FC3; negative and NaN map to 0).
  static cv::Mat toTone(const cv::Mat& x, float scale);
  /// Linear radiance of tone values `t` (CV_32FC3, clamped to [0, 1]).
  static cv::Mat fromTone(const cv::Mat& t, float scale);
};

struct InpaintOptions {
  /// A pixel of the 256 x 128 network input counts as known when at least this share of the
  /// full-resolution pixels it covers is known; its value is the mean of those.
  float knownShareThreshold = 0.5f;
  /// Throws PreconditionError when a value is out of range.
  void validate() const;
};

/// Loads the ONNX network once and completes panoramas with it. Not thread-safe (one OpenCV DNN
/// net inside); use one Inpainter per thread. OpenCV's global thread count applies
/// (cv::setNumThreads).
class Inpainter {
 public:
  /// Loads the ONNX model at `modelPath`. Throws InputError naming the file when it is missing,
  /// unreadable or not a network with a 1 x 4 x 128 x 256 input and 1 x 3 x 128 x 256 output.
  explicit Inpainter(const std::string& modelPath, InpaintOptions options = {});
  ~Inpainter();
  Inpainter(Inpainter&&) noexcept;
  Inpainter& operator=(Inpainter&&) noexcept;

  /// Completes `panorama` (CV_32FC3, linear RGB, W = 2H, H >= 4, any resolution) where
  /// `knownMask` (CV_8UC1, same size, non-zero = known) is 0. Returns CV_32FC3 linear RGB of the
  /// input size: known pixels bit-identical to the input, holes filled by the pull-push baseline
  /// (completePullPush, full resolution) plus the network's correction of it: the network runs at
  /// 256 x 128 on the area-averaged known pixels with the holes pre-filled by pull-push, and the
  /// difference between its output and that input is upsampled bilinearly (horizontal
  /// wrap-around) and added in the tone domain. The fill meets the known pixels without a seam.
  /// Hole pixels of the input are never read (they may be NaN). An all-known mask returns a copy
  /// of the input; an all-unknown mask returns the network's guess from a uniform mid-grey input
  /// (geometric-mean luminance 0.18). Throws PreconditionError on a wrong type, a size that is
  /// not 2:1 (or H < 4), or a mask of another size.
  cv::Mat complete(const cv::Mat& panorama, const cv::Mat& knownMask);

  /// The raw network: `input` is a CV_32F blob 1 x 4 x 128 x 256 (packNetworkInput); returns the
  /// 1 x 3 x 128 x 256 blob, 2t - 1 of R, G, B (the caller clamps to [-1, 1]). For tests and tools
  /// that need the network alone.
  cv::Mat forward(const cv::Mat& input);

  const InpaintOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

/// The network's input blob (what Inpainter::complete passes to Inpainter::forward):
/// 1 x 4 x 128 x 256 CV_32F, channels 2t - 1 of R, G, B of `tone` (CV_32FC3, 256 x 128, tone
/// values t in [0, 1] of ToneMapping with the holes already filled by pull-push), then the mask of
/// `known` (CV_8UC1, 256 x 128, non-zero = known) as 1 / 0. Throws PreconditionError on other
/// types or sizes.
cv::Mat packNetworkInput(const cv::Mat& tone, const cv::Mat& known);

/// Pull-push completion with the same contract as Inpainter::complete (known pixels unchanged,
/// linear RGB in and out); the fill is computed in the tone domain of ToneMapping, so that bright
/// sources do not bleed into the holes as they would in linear radiance. Throws PreconditionError
/// as complete() does, and when no pixel is known.
cv::Mat completePullPush(const cv::Mat& panorama, const cv::Mat& knownMask);

/// Writes a panorama atomically: .hdr / .exr as linear float, .png / .jpg tone-mapped for display
/// (exposure to mid-grey 0.18 on the geometric-mean luminance, Reinhard x / (1 + x), sRGB).
/// Throws PreconditionError unless `panorama` is CV_32FC3, InputError on an unknown extension or a
/// failed write.
void writePanorama(const std::string& path, const cv::Mat& panorama);

}  // namespace geomr
