// The Aravis camera driver, the class behind its registered factory. Only the driver's
// sources and the tests include it; everything else opens the device through the
// registry (toile/drivers/aravis_camera.h).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include "toile/drivers/aravis_camera.h"
#include "toile/drivers/camera.h"

typedef struct _ArvCamera ArvCamera;
typedef struct _ArvStream ArvStream;
typedef struct _ArvBuffer ArvBuffer;

namespace toile::drivers {

struct AravisCameraStats {
  uint64_t frames = 0;      // frames returned
  uint64_t incomplete = 0;  // returned marked incomplete (missing packets, size mismatch...)
  uint64_t stale_dropped =
      0;  // frames from before a trigger, or late for an earlier one: not returned
  uint64_t timeouts = 0;
  uint64_t reconnects = 0;
  uint64_t stream_failures = 0, stream_underruns = 0;  // Aravis' own stream counters
};

class AravisCamera : public Camera {
 public:
  static Result<std::unique_ptr<AravisCamera>> Open(AravisCameraOptions options);
  ~AravisCamera() override;

  DeviceIdentity Identity() const override;
  Status CheckHealth() override;
  Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) override;

  CameraCapabilities Capabilities() const override;
  Result<CaptureSettings> Configure(const CaptureSettings& wanted) override;
  CaptureSettings Settings() const override;
  Result<Frame> Capture(Milliseconds timeout, std::stop_token stop = {}) override;
  Result<int> FlushStale() override;

  AravisCameraStats Stats() const;
  int packet_size() const;  // GigE: what was negotiated

 private:
  explicit AravisCamera(AravisCameraOptions options);
  Status OpenLocked();
  Result<std::string> FindLocked();
  CameraCapabilities QueryCapabilitiesLocked();
  void CloseLocked();
  Status ApplyLocked(const CaptureSettings& settings);
  Status StartStreamLocked();
  Status TriggerLocked(std::chrono::steady_clock::time_point deadline, Milliseconds timeout,
                       std::stop_token stop, const std::string& device, uint64_t& trigger_time_ns);
  Result<Frame> DecodeBufferLocked(ArvBuffer* buffer, const std::string& device);
  void StopStreamLocked();
  int FlushLocked();
  bool HealthyLocked();
  std::string Describe() const;
  static void OnControlLost(void* device, void* self);

  AravisCameraOptions options_;
  mutable std::mutex mutex_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  size_t payload_ = 0;
  int packet_size_ = 0;
  mutable std::mutex identity_mutex_;  // identity_ only: Describe() is called under mutex_
  DeviceIdentity identity_;
  CameraCapabilities capabilities_;
  CaptureSettings settings_;
  bool configured_ = false;
  std::atomic<bool> lost_{false};
  // After a software-triggered capture gave up: until then, frames still coming are its own.
  std::chrono::steady_clock::time_point quiet_until_{};
  AravisCameraStats stats_;
};

}  // namespace toile::drivers
