#pragma once
// Headless OpenGL 4.5 core context through EGL, without a display or a window.

#include <memory>
#include <string>

namespace geomr {

/// Which EGL platform GlContext uses.
enum class GlPlatform {
  /// A hardware EGL device (EGL_EXT_platform_device, as NVIDIA's driver offers) when one exists,
  /// else Mesa's surfaceless platform (llvmpipe on machines without a GPU), else a software EGL
  /// device.
  Automatic,
  Device,       ///< EGL_PLATFORM_DEVICE_EXT, first device that gives a 4.5 core context
  Surfaceless,  ///< EGL_PLATFORM_SURFACELESS_MESA
};

struct GlContextOptions {
  GlPlatform platform = GlPlatform::Automatic;
  /// A debug context whose GL_DEBUG_TYPE_ERROR messages become exceptions (checkErrors()).
#ifdef NDEBUG
  bool debug = false;
#else
  bool debug = true;
#endif
};

/// An OpenGL 4.5 core profile context, current on the creating thread for its whole life.
/// Rendering happens into framebuffer objects: there is no default framebuffer.
///
/// One context per thread; GeoMR's renderers keep a reference to the context they were made with.
class GlContext {
 public:
  /// Throws EnvironmentError naming every platform tried and why it failed (no EGL, no device,
  /// no OpenGL 4.5 core profile) when no context can be made.
  explicit GlContext(const GlContextOptions& options = {});
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

  /// GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" or "NVIDIA H100 .../PCIe/SSE2".
  std::string renderer() const;
  /// GL_VERSION.
  std::string version() const;
  /// "device" or "surfaceless".
  std::string platform() const;

  /// Makes the context current on the calling thread.
  void makeCurrent();
  /// Throws geomr::Error naming `where` if glGetError() or (debug contexts) the debug output
  /// reported an error since the last check.
  void checkErrors(const char* where);

 private:
  struct Impl;
  std::unique_ptr<Impl> mImpl;
};

}  // namespace geomr
