// An OpenGL 4.5 core context through EGL: surfaceless (offscreen, what tests and benchmarks use;
// Mesa's llvmpipe where there is no GPU) or on an X11 window (the viewer).
#pragma once

#include <EGL/egl.h>

#include <memory>
#include <string>

#include "toile/core/error.h"

namespace toile::render::detail {

class EglContext {
 public:
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  static Result<std::unique_ptr<EglContext>> Surfaceless();
  // `display` is an X11 Display*, `window` an X11 Window.
  static Result<std::unique_ptr<EglContext>> ForX11Window(void* display, unsigned long window);

  Status MakeCurrent();
  Status SwapBuffers();
  const std::string& renderer() const { return renderer_; }  // GL_RENDERER, GL_VERSION

 private:
  EglContext() = default;
  static Result<std::unique_ptr<EglContext>> Create(EGLenum platform, void* native_display,
                                                    bool window, unsigned long native_window);

  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;
  std::string renderer_;
};

}  // namespace toile::render::detail
