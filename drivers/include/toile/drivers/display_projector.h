// A plain HDMI projector: patterns shown full screen on a named monitor (GLFW, OpenGL), one
// projector pixel per pattern pixel, no scaling, no colour management. Registered as "display":
//
//   projector: {driver: display, monitor: HDMI-1}
//
// Show returns once the frame has been swapped in with vsync on and a second swap has waited
// for the next vertical blank, so the pattern is on screen when the camera is triggered.
// All GLFW and GL calls run on one thread the projector owns.
#pragma once

#include <string>

#include "toile/drivers/registry.h"

namespace toile::drivers {

struct DisplayProjectorOptions {
  std::string driver;
  std::string monitor;  // the monitor's name (xrandr's output name); empty: the only monitor
  int width = 0;        // expected mode; 0: whatever the monitor runs at
  int height = 0;
  int settle_frames = 1;  // extra vertical blanks waited after a pattern is swapped in

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v("monitor", monitor);
    v("width", width);
    v("height", height);
    v("settle_frames", settle_frames);
  }
  Status Validate() const;
};

Result<DisplayProjectorOptions> ReadDisplayProjectorOptions(const ConfigNode& section);
Status RegisterDisplayDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
