// The display projector driver, the class behind its registered factory. Only the driver's
// sources and the tests include it; everything else opens the device through the
// registry (toile/drivers/display_projector.h).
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

#include "toile/drivers/display_projector.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {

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

}  // namespace toile::drivers
