// UVC and other V4L2 cameras. Registered as "v4l2":
//
//   camera: {driver: v4l2, device: /dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0,
//            width: 1920, height: 1080, buffers: 4}
//
// Every system call goes through V4l2Io, so the driver runs unchanged against the kernel or
// against an emulated device (sim/v4l2_device.h) that follows the V4L2 specification.
// V4L2 cameras free-run; a software-trigger capture returns the first frame whose exposure
// began after the call, and a settings change is followed by `settle_frames` dropped frames
// (UVC applies controls a frame or two late).
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "toile/drivers/camera.h"
#include "toile/drivers/registry.h"

struct v4l2_buffer;

namespace toile::drivers {

// The system calls the driver makes, with their kernel semantics: -1 and errno on failure.
class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  virtual int Open(const char* path, int flags) = 0;
  virtual int Close(int fd) = 0;
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int Munmap(void* address, size_t length) = 0;
  virtual int Poll(pollfd* fds, nfds_t n, int timeout_ms) = 0;
};

// The kernel's.
std::shared_ptr<V4l2Io> SystemV4l2Io();

struct V4l2CameraOptions {
  std::string driver;
  std::string device;  // /dev/videoN, or better a /dev/v4l/by-id/ link
  int width = 0;       // 0: what the device offers first
  int height = 0;
  int buffers = 4;         // mmap streaming buffers asked for (the driver may grant others)
  int settle_frames = 2;   // frames dropped after a settings change
  double gain_per_db = 1;  // V4L2 gain units per dB (device-specific)
  double backoff_initial_ms = 100;
  double backoff_max_ms = 2000;

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v.Required("device", device);
    v("width", width);
    v("height", height);
    v("buffers", buffers);
    v("settle_frames", settle_frames);
    v("gain_per_db", gain_per_db);
    v("backoff_initial_ms", backoff_initial_ms);
    v("backoff_max_ms", backoff_max_ms);
  }
  Status Validate() const;
};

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

Result<V4l2CameraOptions> ReadV4l2CameraOptions(const ConfigNode& section);

// Registers the "v4l2" camera (on the kernel's system calls).
Status RegisterV4l2Drivers(DeviceRegistry& registry);

}  // namespace toile::drivers
