// The LightCrafter projector driver, the class behind its registered factory. Only the driver's
// sources and the tests include it; everything else opens the device through the
// registry (toile/drivers/lightcrafter.h).
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "display/display_projector.h"
#include "toile/drivers/lightcrafter.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {

class LightCrafterProjector : public Projector {
 public:
  // Opens (and, on a reconnect, reopens) the USB side; the default opens the LightCrafter
  // through libusb.
  using TransportFactory = std::function<Result<std::unique_ptr<HidTransport>>()>;
  // `transport` may be given (tests): it is used first, and `reopen` (when given) after it.
  static Result<std::unique_ptr<LightCrafterProjector>> Open(
      LightCrafterOptions options, std::unique_ptr<HidTransport> transport = nullptr,
      TransportFactory reopen = nullptr);

  DeviceIdentity Identity() const override;
  Status CheckHealth() override;
  Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) override;

  ProjectorCapabilities Capabilities() const override;
  Status Prepare(const PatternSequence& sequence, Milliseconds timeout) override;
  Status Show(int index, Milliseconds timeout, std::stop_token stop = {}) override;
  Status ShowSolid(uint8_t level, Milliseconds timeout) override;
  Status SetTriggerOutput(TriggerMode mode) override;
  std::optional<int> Showing() const override;

  // Stops the sequence, sets it up from scratch by the recipe, validates it, starts it.
  Status StartVideoSequence();

 private:
  LightCrafterProjector(LightCrafterOptions options, std::unique_ptr<Dlpc350> device,
                        std::unique_ptr<DisplayProjector> display, TransportFactory reopen);
  std::string Describe() const;
  // A new USB connection when the old one no longer answers.
  Status ReopenUsb();

  LightCrafterOptions options_;
  TransportFactory reopen_;
  std::unique_ptr<Dlpc350> device_;  // replaced by ReopenUsb under mutex_
  std::unique_ptr<DisplayProjector> display_;
  mutable std::mutex mutex_;
  bool running_ = false;
  // Where the USB side is, for messages from any thread: its own lock, never held with mutex_'s
  // work (Describe is called with mutex_ held).
  mutable std::mutex where_mutex_;
  std::string usb_where_;
};

}  // namespace toile::drivers
