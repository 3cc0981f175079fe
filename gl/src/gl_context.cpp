// Headless EGL context: NVIDIA-style EGL devices or Mesa's surfaceless platform.

#include "geomr/gl/gl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cstring>
#include <sstream>
#include <vector>

#include "geomr/core/error.hpp"
#include "geomr/gl/gl.hpp"

namespace geomr {

struct GlContext::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string platform;
  std::vector<std::string> debugErrors;
};

namespace {

bool hasExtension(const char* list, const char* name) {
  if (!list) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)); p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

std::string eglErrorName(EGLint e) {
  switch (e) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    default: {
      std::ostringstream s;
      s << "EGL error 0x" << std::hex << e;
      return s.str();
    }
  }
}

void APIENTRY onDebugMessage(GLenum, GLenum type, GLuint, GLenum severity, GLsizei,
                             const GLchar* message, const void* user) {
  if (type != GL_DEBUG_TYPE_ERROR && severity != GL_DEBUG_SEVERITY_HIGH) return;
  auto* errors = static_cast<std::vector<std::string>*>(const_cast<void*>(user));
  if (errors->size() < 16) errors->emplace_back(message);
}

/// Initialises `display`, makes a 4.5 core context current; returns "" or the reason it failed.
std::string tryDisplay(EGLDisplay display, bool debug, EGLDisplay& outDisplay,
                       EGLContext& outContext) {
  if (display == EGL_NO_DISPLAY) return "no display (" + eglErrorName(eglGetError()) + ")";
  EGLint major = 0, minor = 0;
  if (!eglInitialize(display, &major, &minor)) {
    return "eglInitialize failed (" + eglErrorName(eglGetError()) + ")";
  }
  auto fail = [&](const std::string& why) {
    eglTerminate(display);
    return why;
  };
  const char* extensions = eglQueryString(display, EGL_EXTENSIONS);
  if (!hasExtension(extensions, "EGL_KHR_surfaceless_context")) {
    return fail("EGL_KHR_surfaceless_context missing");
  }
  if (!eglBindAPI(EGL_OPENGL_API)) return fail("eglBindAPI(EGL_OPENGL_API) failed");
  const EGLint configAttribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint count = 0;
  const bool noConfig = hasExtension(extensions, "EGL_KHR_no_config_context");
  if (!eglChooseConfig(display, configAttribs, &config, 1, &count) || count == 0) {
    if (!noConfig) return fail("no EGL config with EGL_OPENGL_BIT");
    config = nullptr;  // EGL_NO_CONFIG_KHR
  }
  const EGLint contextAttribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                   4,
                                   EGL_CONTEXT_MINOR_VERSION,
                                   5,
                                   EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                   EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                   EGL_CONTEXT_OPENGL_DEBUG,
                                   debug ? EGL_TRUE : EGL_FALSE,
                                   EGL_NONE};
  EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, contextAttribs);
  if (context == EGL_NO_CONTEXT) {
    return fail("no OpenGL 4.5 core context (" + eglErrorName(eglGetError()) + ")");
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
    eglDestroyContext(display, context);
    return fail("eglMakeCurrent failed (" + eglErrorName(eglGetError()) + ")");
  }
  outDisplay = display;
  outContext = context;
  return "";
}

}  // namespace

GlContext::GlContext(const GlContextOptions& options) : mImpl(std::make_unique<Impl>()) {
  const char* clientExtensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  auto getPlatformDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  auto queryDevices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto queryDeviceString = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
      eglGetProcAddress("eglQueryDeviceStringEXT"));
  std::vector<std::string> tried;

  auto tryDevices = [&](bool software) {
    if (!getPlatformDisplay || !queryDevices || !queryDeviceString ||
        !hasExtension(clientExtensions, "EGL_EXT_platform_device")) {
      tried.push_back("device platform: EGL_EXT_platform_device not offered");
      return false;
    }
    EGLDeviceEXT devices[16];
    EGLint count = 0;
    if (!queryDevices(16, devices, &count) || count == 0) {
      tried.push_back("device platform: no EGL device");
      return false;
    }
    for (EGLint i = 0; i < count; ++i) {
      const char* ext = queryDeviceString(devices[i], EGL_EXTENSIONS);
      if (hasExtension(ext, "EGL_MESA_device_software") != software) continue;
      const std::string why =
          tryDisplay(getPlatformDisplay(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr),
                     options.debug, mImpl->display, mImpl->context);
      if (why.empty()) {
        mImpl->platform = software ? "device (software)" : "device";
        return true;
      }
      tried.push_back("device " + std::to_string(i) + ": " + why);
    }
    if (!software) tried.push_back("device platform: no hardware device gave a context");
    return false;
  };
  auto trySurfaceless = [&] {
    if (!getPlatformDisplay || !hasExtension(clientExtensions, "EGL_MESA_platform_surfaceless")) {
      tried.push_back("surfaceless: EGL_MESA_platform_surfaceless not offered");
      return false;
    }
    const std::string why =
        tryDisplay(getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr),
                   options.debug, mImpl->display, mImpl->context);
    if (why.empty()) {
      mImpl->platform = "surfaceless";
      return true;
    }
    tried.push_back("surfaceless: " + why);
    return false;
  };

  bool ok = false;
  switch (options.platform) {
    case GlPlatform::Device:
      ok = tryDevices(false) || tryDevices(true);
      break;
    case GlPlatform::Surfaceless:
      ok = trySurfaceless();
      break;
    case GlPlatform::Automatic:
      ok = tryDevices(false) || trySurfaceless() || tryDevices(true);
      break;
  }
  if (!ok) {
    std::string message = "no headless OpenGL 4.5 context through EGL";
    for (const auto& t : tried) message += "; " + t;
    message +=
        " (install libegl-mesa0 and libgl1-mesa-dri for the CPU renderer, or the GPU's "
        "EGL driver)";
    throw EnvironmentError(message);
  }
  if (options.debug) {
    glEnable(GL_DEBUG_OUTPUT);
    glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
    glDebugMessageCallback(onDebugMessage, &mImpl->debugErrors);
  }
}

GlContext::~GlContext() {
  if (mImpl->display != EGL_NO_DISPLAY) {
    eglMakeCurrent(mImpl->display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(mImpl->display, mImpl->context);
    eglTerminate(mImpl->display);
  }
}

std::string GlContext::renderer() const {
  return reinterpret_cast<const char*>(glGetString(GL_RENDERER));
}
std::string GlContext::version() const {
  return reinterpret_cast<const char*>(glGetString(GL_VERSION));
}
std::string GlContext::platform() const { return mImpl->platform; }

void GlContext::makeCurrent() {
  if (!eglMakeCurrent(mImpl->display, EGL_NO_SURFACE, EGL_NO_SURFACE, mImpl->context)) {
    throw EnvironmentError("eglMakeCurrent failed (" + eglErrorName(eglGetError()) + ")");
  }
}

void GlContext::checkErrors(const char* where) {
  std::string message;
  for (GLenum e; (e = glGetError()) != GL_NO_ERROR;) {
    std::ostringstream s;
    s << " glGetError 0x" << std::hex << e << ";";
    message += s.str();
  }
  for (const auto& m : mImpl->debugErrors) message += " " + m + ";";
  mImpl->debugErrors.clear();
  if (!message.empty()) throw Error(std::string("OpenGL error in ") + where + ":" + message);
}

}  // namespace geomr
