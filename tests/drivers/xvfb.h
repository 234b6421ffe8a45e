// Test helpers: an X server of the test's own (Xvfb), and screenshots of it.
#pragma once

#include <fmt/format.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "toile/core/image.h"

// clang-format off: Xlib defines Status; it comes after every other header.
#include <X11/Xlib.h>
#include <X11/Xutil.h>
#undef Status
// clang-format on

extern char** environ;

namespace toile::testing {

// An X server of its own, on the first free display number (Xvfb -displayfd).
class Xvfb {
 public:
  Xvfb(int width, int height) {
    int fds[2];
    if (pipe(fds) != 0) return;
    const std::string fd = std::to_string(fds[1]);
    const std::string screen = fmt::format("{}x{}x24", width, height);
    const char* argv[] = {"Xvfb",         "-displayfd", fd.c_str(), "-screen", "0",
                          screen.c_str(), "-nolisten",  "tcp",      nullptr};
    if (posix_spawnp(&pid_, "Xvfb", nullptr, nullptr, const_cast<char**>(argv), environ) != 0)
      pid_ = 0;
    close(fds[1]);
    pollfd p{fds[0], POLLIN, 0};
    char number[16] = {};
    if (pid_ && poll(&p, 1, 10000) == 1 && read(fds[0], number, sizeof number - 1) > 0) {
      display_ = fmt::format(":{}", std::atoi(number));
    }
    close(fds[0]);
  }
  ~Xvfb() {
    if (pid_) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  const std::string& display() const { return display_; }

 private:
  pid_t pid_ = 0;
  std::string display_;
};

// The X screen's pixels as grey levels; -1 where red, green and blue differ.
inline std::vector<int> Screenshot(const std::string& display, int width, int height) {
  std::vector<int> grey;
  Display* x = XOpenDisplay(display.c_str());
  if (!x) return grey;
  XImage* image = XGetImage(x, DefaultRootWindow(x), 0, 0, width, height, AllPlanes, ZPixmap);
  if (image) {
    for (int y = 0; y < height; ++y) {
      for (int px = 0; px < width; ++px) {
        const unsigned long p = XGetPixel(image, px, y);
        const int r = (p >> 16) & 0xff, g = (p >> 8) & 0xff, b = p & 0xff;
        grey.push_back(r == g && g == b ? r : -1);
      }
    }
    XDestroyImage(image);
  }
  XCloseDisplay(x);
  return grey;
}

inline int Mismatches(const std::vector<int>& shot, const Image<uint8_t>& pattern) {
  if (shot.size() != static_cast<size_t>(pattern.width()) * pattern.height()) return -1;
  int bad = 0;
  for (int y = 0; y < pattern.height(); ++y)
    for (int x = 0; x < pattern.width(); ++x) bad += shot[y * pattern.width() + x] != pattern(x, y);
  return bad;
}

}  // namespace toile::testing
