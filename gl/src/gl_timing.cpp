// The timing prelude of the GL operations (gl_timing.hpp).

#include "geomr/gl/gl_timing.hpp"

#include "geomr/gl/gl.hpp"

namespace geomr {

GlTiming& GlTiming::operator+=(const GlTiming& other) {
  uploadMs += other.uploadMs;
  drawGpuMs += other.drawGpuMs;
  drawWallMs += other.drawWallMs;
  cpuMs += other.cpuMs;
  wallMs += other.wallMs;
  return *this;
}

void GlOperationTimer::upload(const std::function<void()>& work) {
  mTiming.uploadMs += gl::timeWall(work);
}

void GlOperationTimer::draws(const std::function<void()>& work) {
  const auto [gpu, wall] = gl::timeDraws(work);
  mTiming.drawGpuMs += gpu;
  mTiming.drawWallMs += wall;
}

GlTiming GlOperationTimer::timing() const {
  GlTiming t = mTiming;
  t.wallMs = mWall.elapsedMs();
  return t;
}

}  // namespace geomr
