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
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "toile/sim/frame_log.h"
#include "toile/sim/world.h"

typedef struct _ArvGvFakeCamera ArvGvFakeCamera;

namespace toile::sim {

class SimGigeCamera {
 public:
  using ShowingFn = std::function<std::optional<int>()>;
  // `showing` tells which pattern the projector shows (recorded with each frame; may be empty).
  static Result<std::unique_ptr<SimGigeCamera>> Start(std::shared_ptr<SimWorld> world,
                                                      std::string serial, ShowingFn showing = {},
                                                      double frame_rate_hz = 200);
  // Stops it: the camera vanishes from the network.
  ~SimGigeCamera();

  std::string device_id() const { return "Aravis-Fake-" + serial_; }
  // Each frame leaves this long after it was exposed (a slow link or readout).
  void set_latency_ms(double ms) { latency_ms_ = ms; }

  // What was rendered for each GVSP frame id.
  const FrameLog& frames() const { return frames_; }

 private:
  SimGigeCamera(std::shared_ptr<SimWorld> world, std::string serial, ShowingFn showing);
  void Fill(void* buffer, uint32_t exposure_us, uint32_t gain, uint32_t pixel_format);

  std::shared_ptr<SimWorld> world_;
  std::string serial_;
  ShowingFn showing_;
  ArvGvFakeCamera* camera_ = nullptr;
  FrameLog frames_;
  std::atomic<double> latency_ms_{0};
};

}  // namespace toile::sim
