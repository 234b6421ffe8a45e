#include "toile/render/viewer.h"

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <thread>

#include "gl_renderer.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

// Last: Xlib defines macros (Status, Bool, None) that clash with ours.
#include <X11/Xlib.h>
#include <X11/Xutil.h>
#include <X11/keysym.h>
#undef Status

namespace toile::render {
namespace {

class Window {
 public:
  ~Window() {
    if (display_) {
      if (window_) XDestroyWindow(display_, window_);
      XCloseDisplay(display_);
    }
  }
  Status Open(const std::string& name, int width, int height) {
    display_ = XOpenDisplay(name.empty() ? nullptr : name.c_str());
    if (!display_)
      return MakeError(ErrorCode::kUnsupported,
                       "cannot open the X display {}: set DISPLAY or pass --display "
                       "(toile render writes pictures without one)",
                       !name.empty() ? fmt::format("'{}'", name)
                       : std::getenv("DISPLAY")
                           ? fmt::format("'{}' (DISPLAY)", std::getenv("DISPLAY"))
                           : std::string("(DISPLAY is not set)"));
    const int screen = DefaultScreen(display_);
    window_ = XCreateSimpleWindow(display_, RootWindow(display_, screen), 0, 0, unsigned(width),
                                  unsigned(height), 0, BlackPixel(display_, screen),
                                  BlackPixel(display_, screen));
    XSelectInput(display_, window_,
                 ExposureMask | KeyPressMask | ButtonPressMask | ButtonReleaseMask |
                     PointerMotionMask | StructureNotifyMask);
    delete_ = XInternAtom(display_, "WM_DELETE_WINDOW", False);
    XSetWMProtocols(display_, window_, &delete_, 1);
    XStoreName(display_, window_, "toile view");
    XMapWindow(display_, window_);
    XFlush(display_);
    return Ok();
  }
  void SetTitle(const std::string& title) { XStoreName(display_, window_, title.c_str()); }
  Display* display() const { return display_; }
  ::Window window() const { return window_; }
  Atom delete_atom() const { return delete_; }

 private:
  Display* display_ = nullptr;
  ::Window window_ = 0;
  Atom delete_ = 0;
};

RenderMode NextMode(RenderMode m) {
  for (size_t k = 0; k < std::size(kAllModes); ++k)
    if (kAllModes[k] == m) return kAllModes[(k + 1) % std::size(kAllModes)];
  return RenderMode::kAdaptive;
}

}  // namespace

Status ViewerOptions::Validate() const {
  return Check()
      .InRange("width", width, 64, 8192)
      .InRange("height", height, 64, 8192)
      .NonNegative("close_after_s", close_after_s)
      .Nested("view", view.Validate())
      .Nested("render", render.Validate())
      .Done();
}

namespace {

// What the viewer shows, and where a drag began.
struct ViewerState {
  ViewSpec view;
  Light light;
  RenderOptions render;
  int width = 0, height = 0;
  int drag_button = 0, last_x = 0, last_y = 0;
  bool running = true, dirty = true;
};

// One X event applied: a resize, the window closed, the wheel's zoom, a drag orbiting the view
// (left button) or the lamp (others), a key (q quit, m mode, b boxes, s screenshot).
Status HandleEvent(const XEvent& e, Atom delete_atom, ViewerState& s,
                   const std::function<Status()>& screenshot) {
  auto log = Logger("render");
  switch (e.type) {
    case ConfigureNotify:
      s.width = std::max(64, e.xconfigure.width);
      s.height = std::max(64, e.xconfigure.height);
      s.dirty = true;
      break;
    case Expose:
      s.dirty = true;
      break;
    case ClientMessage:
      if (Atom(e.xclient.data.l[0]) == delete_atom) s.running = false;
      break;
    case ButtonPress:
      if (e.xbutton.button == Button4 || e.xbutton.button == Button5) {
        s.view.zoom =
            std::clamp(s.view.zoom * (e.xbutton.button == Button4 ? 1.15 : 1 / 1.15), 0.2, 20.0);
        s.dirty = true;
      } else {
        s.drag_button = int(e.xbutton.button);
        s.last_x = e.xbutton.x;
        s.last_y = e.xbutton.y;
      }
      break;
    case ButtonRelease:
      s.drag_button = 0;
      break;
    case MotionNotify:
      if (s.drag_button) {
        const int dx = e.xmotion.x - s.last_x, dy = e.xmotion.y - s.last_y;
        s.last_x = e.xmotion.x;
        s.last_y = e.xmotion.y;
        if (s.drag_button == Button1) {
          s.view.azimuth_deg -= 0.4 * dx;
          s.view.angle_deg = std::clamp(s.view.angle_deg + 0.3 * dy, 0.0, 85.0);
        } else {
          s.light.azimuth_deg -= 0.5 * dx;
          s.light.elevation_deg = std::clamp(s.light.elevation_deg - 0.3 * dy, 1.0, 90.0);
        }
        s.dirty = true;
      }
      break;
    case KeyPress: {
      XKeyEvent key_event = e.xkey;
      const KeySym key = XLookupKeysym(&key_event, 0);
      if (key == XK_q || key == XK_Escape) s.running = false;
      if (key == XK_m) {
        s.render.mode = NextMode(s.render.mode);
        log->info("viewer: mode {}", ModeName(s.render.mode));
      }
      if (key == XK_b) {
        s.render.show_boxes = !s.render.show_boxes;
        log->info("viewer: boxes {}", s.render.show_boxes ? "shown" : "hidden");
      }
      if (key == XK_s) TOILE_RETURN_IF_ERROR(screenshot());
      s.dirty = true;
      break;
    }
    default:
      break;
  }
  return Ok();
}

}  // namespace

Status RunViewer(std::shared_ptr<const DigitalCopy> copy, const ViewerOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (!copy) return MakeError(ErrorCode::kInvalidArgument, "no copy to view");
  TOILE_RETURN_IF_ERROR(processing::ValidateCopy(*copy));
  auto log = Logger("render");
  Window window;
  TOILE_RETURN_IF_ERROR(window.Open(options.display, options.width, options.height));
  TOILE_ASSIGN_OR_RETURN(auto context,
                         detail::EglContext::ForX11Window(window.display(), window.window()));
  TOILE_ASSIGN_OR_RETURN(auto renderer, detail::GlRenderer::Create(copy, std::move(context)));
  log->info(
      "viewer: {}; drag to orbit, wheel to zoom, right drag for the lamp, m mode, b boxes, s "
      "screenshot, q quit",
      renderer->Name());

  ViewerState s{options.view, options.light, options.render, options.width, options.height};
  s.render.supersampling = 1;  // interactive
  const auto start = std::chrono::steady_clock::now();
  auto screenshot = [&]() -> Status {
    if (options.screenshot.empty()) return Ok();
    const Camera camera = MakeCamera(*copy, s.view, s.width, s.height);
    TOILE_ASSIGN_OR_RETURN(Frame frame, renderer->Render(camera, s.light, s.render));
    const Image<uint8_t> picture = ToPicture(frame);
    TOILE_RETURN_IF_ERROR(WriteImage(options.screenshot, picture.view()));
    log->info("viewer: screenshot -> {}", options.screenshot);
    return Ok();
  };
  while (s.running) {
    while (XPending(window.display())) {
      XEvent e;
      XNextEvent(window.display(), &e);
      TOILE_RETURN_IF_ERROR(HandleEvent(e, window.delete_atom(), s, screenshot));
    }
    if (options.close_after_s > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
            options.close_after_s)
      s.running = false;
    if (!s.running) break;
    if (!s.dirty) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const Camera camera = MakeCamera(*copy, s.view, s.width, s.height);
    TOILE_ASSIGN_OR_RETURN(auto counts, renderer->Draw(camera, s.light, s.render));
    TOILE_RETURN_IF_ERROR(renderer->Present(s.width, s.height));
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    window.SetTitle(fmt::format(
        "toile view: {} {:.0f} deg, zoom {:.2f}: {} boxes ({} opaque), {:.1f} ms",
        ModeName(s.render.mode), s.view.angle_deg, s.view.zoom, counts.first, counts.second, ms));
    s.dirty = false;
  }
  return screenshot();
}

}  // namespace toile::render
