#include "egl_context.h"

#define GL_GLEXT_PROTOTYPES
#include <EGL/eglext.h>
#include <GL/glcorearb.h>
#include <fmt/format.h>

namespace toile::render::detail {
namespace {

std::string EglErrorName(EGLint e) {
  switch (e) {
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_NATIVE_WINDOW:
      return "EGL_BAD_NATIVE_WINDOW";
    default:
      return fmt::format("0x{:04x}", e);
  }
}

std::unexpected<Error> EglError(std::string_view step) {
  return std::unexpected(
      Error(ErrorCode::kUnsupported,
            fmt::format("EGL: {} failed ({}): no OpenGL 4.5 here; use --backend cpu", step,
                        EglErrorName(eglGetError()))));
}

}  // namespace

EglContext::~EglContext() {
  if (display_ == EGL_NO_DISPLAY) return;
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (surface_ != EGL_NO_SURFACE) eglDestroySurface(display_, surface_);
  if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
  // The display is shared by every context of the process: left initialised.
}

Result<std::unique_ptr<EglContext>> EglContext::Surfaceless() {
  return Create(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, false, 0);
}

Result<std::unique_ptr<EglContext>> EglContext::ForX11Window(void* display, unsigned long window) {
  return Create(EGL_PLATFORM_X11_KHR, display, true, window);
}

Result<std::unique_ptr<EglContext>> EglContext::Create(EGLenum platform, void* native_display,
                                                       bool window, unsigned long native_window) {
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (!get_display) return EglError("eglGetPlatformDisplayEXT lookup");
  std::unique_ptr<EglContext> c(new EglContext);
  c->display_ = get_display(platform, native_display, nullptr);
  if (c->display_ == EGL_NO_DISPLAY) return EglError("eglGetPlatformDisplayEXT");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(c->display_, &major, &minor)) {
    c->display_ = EGL_NO_DISPLAY;
    return EglError("eglInitialize");
  }
  if (!eglBindAPI(EGL_OPENGL_API)) return EglError("eglBindAPI(EGL_OPENGL_API)");
  // The surfaceless platform has no window configs: ask for PBUFFER (reference note A2).
  const EGLint config_attributes[] = {EGL_SURFACE_TYPE,
                                      window ? EGL_WINDOW_BIT : EGL_PBUFFER_BIT,
                                      EGL_RENDERABLE_TYPE,
                                      EGL_OPENGL_BIT,
                                      EGL_RED_SIZE,
                                      8,
                                      EGL_GREEN_SIZE,
                                      8,
                                      EGL_BLUE_SIZE,
                                      8,
                                      EGL_NONE};
  EGLConfig config = nullptr;
  EGLint configs = 0;
  if (!eglChooseConfig(c->display_, config_attributes, &config, 1, &configs) || configs < 1)
    return EglError("eglChooseConfig");
  const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION,
                                       4,
                                       EGL_CONTEXT_MINOR_VERSION,
                                       5,
                                       EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                       EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                       EGL_NONE};
  c->context_ = eglCreateContext(c->display_, config, EGL_NO_CONTEXT, context_attributes);
  if (c->context_ == EGL_NO_CONTEXT) return EglError("eglCreateContext (OpenGL 4.5 core)");
  if (window) {
    // An sRGB surface where EGL offers one: the frames are linear radiance.
    const EGLint srgb[] = {EGL_GL_COLORSPACE_KHR, EGL_GL_COLORSPACE_SRGB_KHR, EGL_NONE};
    c->surface_ =
        eglCreateWindowSurface(c->display_, config, EGLNativeWindowType(native_window), srgb);
    if (c->surface_ == EGL_NO_SURFACE)
      c->surface_ =
          eglCreateWindowSurface(c->display_, config, EGLNativeWindowType(native_window), nullptr);
    if (c->surface_ == EGL_NO_SURFACE) return EglError("eglCreateWindowSurface");
  }
  TOILE_RETURN_IF_ERROR(c->MakeCurrent());
  c->renderer_ = fmt::format("{} ({})", reinterpret_cast<const char*>(glGetString(GL_RENDERER)),
                             reinterpret_cast<const char*>(glGetString(GL_VERSION)));
  return c;
}

Status EglContext::MakeCurrent() {
  if (!eglMakeCurrent(display_, surface_, surface_, context_)) return EglError("eglMakeCurrent");
  return Ok();
}

Status EglContext::SwapBuffers() {
  if (surface_ != EGL_NO_SURFACE && !eglSwapBuffers(display_, surface_))
    return EglError("eglSwapBuffers");
  return Ok();
}

}  // namespace toile::render::detail
