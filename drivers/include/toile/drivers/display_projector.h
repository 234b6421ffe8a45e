// A plain HDMI projector: patterns shown full screen on a named monitor (GLFW, OpenGL), one
// projector pixel per pattern pixel, no scaling, no colour management. Registered as "display":
//
//   projector: {driver: display, monitor: HDMI-1}
//
// Show returns once the frame has been swapped in with vsync on and a second swap has waited
// for the next vertical blank, so the pattern is on screen when the camera is triggered.
// All GLFW and GL calls run on one thread the projector owns.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "toile/drivers/projector.h"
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

class DisplayProjector : public Projector {
 public:
  static Result<std::unique_ptr<DisplayProjector>> Open(DisplayProjectorOptions options);
  ~DisplayProjector() override;

  DeviceIdentity Identity() const override;
  Status CheckHealth() override;
  Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) override;

  ProjectorCapabilities Capabilities() const override;
  Status Prepare(const PatternSequence& sequence, Milliseconds timeout) override;
  Status Show(int index, Milliseconds timeout, std::stop_token stop = {}) override;
  Status ShowSolid(uint8_t level, Milliseconds timeout) override;
  Status SetTriggerOutput(TriggerMode mode) override;
  std::optional<int> Showing() const override;

  // Shows one 8-bit image (the projector's size) as it is: what Show and ShowSolid do.
  Status ShowImage(const Image<uint8_t>& image, Milliseconds timeout);
  // Frames swapped in since opened.
  uint64_t frames_shown() const;

  struct Window;  // GLFW window and GL objects, owned by the display thread

 private:
  explicit DisplayProjector(DisplayProjectorOptions options);
  // Runs `task` on the display thread; kTimeout when it has not finished by `timeout`.
  Status Run(std::function<Status()> task, Milliseconds timeout, std::string_view what);
  void Loop(std::stop_token stop);
  Status OpenWindow();
  Status Draw(int texture);
  std::string Describe() const;

  DisplayProjectorOptions options_;
  std::unique_ptr<Window> window_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::packaged_task<Status()>> tasks_;
  DeviceIdentity identity_;
  ProjectorCapabilities capabilities_;
  PatternSequence sequence_;
  std::optional<int> showing_;
  uint64_t frames_ = 0;
  std::jthread thread_;
};

Result<DisplayProjectorOptions> ReadDisplayProjectorOptions(const ConfigNode& section);
Status RegisterDisplayDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
