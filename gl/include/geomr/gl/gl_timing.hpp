#pragma once
// Timing of one GL operation (texture uploads, then draws), written once for the GL paths of
// lighting/ (GlPrefilter) and environment/ (GlLookupTexture, GlStitcher). No GL declarations
// here: those modules' public headers include it.

#include <functional>

#include "geomr/core/stopwatch.hpp"

namespace geomr {

/// Time of one GL operation, milliseconds. The draws are measured with a GL_TIME_ELAPSED query
/// (read back after the work, so reading blocks) and with the CPU clock up to a glFinish; uploads
/// with the CPU clock up to a glFinish only (llvmpipe's GL_TIME_ELAPSED over a range without draws
/// is not reliable). On llvmpipe the first query of a program can return garbage: a GPU time
/// larger than the wall time of the same range is reported as NaN.
struct GlTiming {
  double uploadMs = 0.0;    ///< texture uploads (and mipmap generation), CPU clock + glFinish
  double drawGpuMs = 0.0;   ///< the draw calls of the method, GL_TIME_ELAPSED (NaN: invalid)
  double drawWallMs = 0.0;  ///< the same draws, CPU clock + glFinish
  double cpuMs = 0.0;       ///< work on the CPU inside the call (e.g. the SH2 diffuse probe)
  double wallMs = 0.0;      ///< the whole call without read-backs, CPU clock

  /// Field by field: the timing of an operation made of two (a NaN GPU time stays NaN).
  GlTiming& operator+=(const GlTiming& other);
};

/// Measures one GL operation as GlTiming defines it: the wall clock runs from construction,
/// upload() and draws() time the GL work they run (each blocks on glFinish). Needs a current GL
/// context.
class GlOperationTimer {
 public:
  /// Runs `work` (texture uploads) and adds its time to uploadMs.
  void upload(const std::function<void()>& work);
  /// Runs `work` (draw calls) and adds its GPU and wall time to drawGpuMs and drawWallMs.
  void draws(const std::function<void()>& work);
  /// The timing so far, wallMs = milliseconds since construction.
  GlTiming timing() const;

 private:
  Stopwatch mWall;
  GlTiming mTiming;
};

}  // namespace geomr
