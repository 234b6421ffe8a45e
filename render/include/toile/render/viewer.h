// `toile view`: a window on the digital copy (X11, OpenGL 4.5 through EGL) — the virtual gallery.
// Left drag orbits, the wheel zooms, right drag moves the lamp; m cycles the modes, b shows the
// boxes tinted by their alpha, s writes a screenshot, q or Escape closes.
#pragma once

#include <memory>
#include <string>

#include "toile/render/renderer.h"

namespace toile::render {

struct ViewerOptions {
  int width = 1024, height = 768;
  ViewSpec view;
  Light light;
  RenderOptions render;
  double close_after_s = 0;  // 0: until closed
  std::string screenshot;    // written by `s` and when the window closes
  std::string display;       // X display; empty: $DISPLAY

  Status Validate() const;
};

// Runs until the window is closed. Each key and mode change is logged (logger "render").
Status RunViewer(std::shared_ptr<const DigitalCopy> copy, const ViewerOptions& options);

}  // namespace toile::render
