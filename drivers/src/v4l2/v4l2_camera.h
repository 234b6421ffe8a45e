// The V4L2 camera driver, the class behind its registered factory. Only the driver's
// sources and the tests include it; everything else opens the device through the
// registry (toile/drivers/v4l2_camera.h).
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "toile/drivers/camera.h"
#include "toile/drivers/v4l2_camera.h"

struct v4l2_buffer;

namespace toile::drivers {

struct V4l2CameraStats {
  uint64_t frames = 0;             // returned
  uint64_t incomplete = 0;         // V4L2_BUF_FLAG_ERROR, short payload, undecodable MJPEG
  uint64_t dropped_by_device = 0;  // gaps in the device's sequence numbers
  uint64_t stale_dropped = 0;      // frames from before a trigger or a settings change
  uint64_t reconnects = 0;
};

class V4l2Camera : public Camera {
 public:
  static Result<std::unique_ptr<V4l2Camera>> Open(V4l2CameraOptions options,
                                                  std::shared_ptr<V4l2Io> io = SystemV4l2Io());
  ~V4l2Camera() override;

  DeviceIdentity Identity() const override;
  Status CheckHealth() override;
  Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) override;

  CameraCapabilities Capabilities() const override;
  Result<CaptureSettings> Configure(const CaptureSettings& wanted) override;
  CaptureSettings Settings() const override;
  Result<Frame> Capture(Milliseconds timeout, std::stop_token stop = {}) override;
  Result<int> FlushStale() override;

  V4l2CameraStats Stats() const;

 private:
  V4l2Camera(V4l2CameraOptions options, std::shared_ptr<V4l2Io> io);
  struct Buffer {
    void* data = nullptr;
    size_t length = 0;
  };
  Status OpenLocked();
  void CloseLocked();
  Status SetFormatLocked(PixelFormat format);
  Status StartLocked();
  void StopLocked();
  Status SetControlsLocked(const CaptureSettings& settings, CaptureSettings& applied);
  int FlushLocked();
  // When the frame's exposure began (V4L2 end-of-frame stamps minus the exposure).
  int64_t StartNs(const v4l2_buffer& buffer) const;
  Frame DecodeBufferLocked(const v4l2_buffer& buffer, int64_t stamp_ns);
  // An ioctl retried on EINTR; errors name the request and the device.
  Status Xioctl(unsigned long request, void* arg, std::string_view what);
  Error Lost(std::string_view what);
  std::string Describe() const;

  V4l2CameraOptions options_;
  std::shared_ptr<V4l2Io> io_;
  mutable std::mutex mutex_;
  int fd_ = -1;
  bool streaming_ = false;
  std::vector<Buffer> buffers_;
  uint32_t fourcc_ = 0;
  int width_ = 0, height_ = 0, bytes_per_line_ = 0;
  size_t image_size_ = 0;
  DeviceIdentity identity_;
  CameraCapabilities capabilities_;
  bool has_exposure_ = false, has_gain_ = false;
  CaptureSettings settings_;
  bool configured_ = false;
  int settle_left_ = 0;            // frames begun after changed_at_ still to drop
  double settle_exposure_us_ = 0;  // the longer of the exposures before and after the change
  std::chrono::steady_clock::time_point changed_at_{};  // the last settings change
  std::chrono::steady_clock::time_point not_before_{};  // frames exposed earlier are stale
  int64_t last_sequence_ = -1;
  std::atomic<bool> lost_{false};
  V4l2CameraStats stats_;
};

}  // namespace toile::drivers
