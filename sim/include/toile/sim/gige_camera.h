// A GigE Vision camera of the simulated rig: Aravis' fake GigE camera on the loopback
// interface, whose every frame is what the simulated camera sees at the moment it is taken
// (the projector's pattern, the lamp, the targets), at the exposure, gain and pixel format the
// client set over GVCP. The real Aravis path runs end to end: discovery, GVCP control, GVSP
// packets. For the driver's tests it keeps what it rendered for each frame id.
//
//   auto camera = SimGigeCamera::Start(world, "SIM-GV1", [&] { return projector.Showing(); });
//   // open it with {driver: aravis, id: (*camera)->device_id()}
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "toile/sim/world.h"

typedef struct _ArvGvFakeCamera ArvGvFakeCamera;

namespace toile::sim {

class SimGigeCamera {
 public:
  using ShowingFn = std::function<std::optional<int>()>;
  // `showing` tells which pattern the projector shows (recorded with each frame; may be empty).
  static Result<std::unique_ptr<SimGigeCamera>> Start(std::shared_ptr<SimWorld> world, std::string serial,
                                                      ShowingFn showing = {}, double frame_rate_hz = 200);
  // Stops it: the camera vanishes from the network.
  ~SimGigeCamera();

  std::string device_id() const { return "Aravis-Fake-" + serial_; }
  // Each frame leaves this long after it was exposed (a slow link or readout).
  void set_latency_ms(double ms) { latency_ms_ = ms; }

  struct Rendered {
    std::optional<int> pattern;  // what the projector showed
    AnyImage image;              // what was sent, as sent
  };
  // What was rendered for GVSP frame id `frame_id` (the last 4096 frames are kept).
  std::optional<Rendered> Find(uint32_t frame_id) const;
  uint64_t frames() const;

 private:
  SimGigeCamera(std::shared_ptr<SimWorld> world, std::string serial, ShowingFn showing);
  void Fill(void* buffer, uint32_t exposure_us, uint32_t gain, uint32_t pixel_format);

  std::shared_ptr<SimWorld> world_;
  std::string serial_;
  ShowingFn showing_;
  ArvGvFakeCamera* camera_ = nullptr;
  mutable std::mutex mutex_;
  std::map<uint32_t, Rendered> rendered_;
  std::deque<uint32_t> order_;  // frame ids, oldest first (they wrap at 65535)
  uint64_t frames_ = 0;
  std::atomic<double> latency_ms_{0};
};

}  // namespace toile::sim
