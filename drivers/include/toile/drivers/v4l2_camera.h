// UVC and other V4L2 cameras. Registered as "v4l2":
//
//   camera: {driver: v4l2, device: /dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0,
//            width: 1920, height: 1080, buffers: 4}
//
// Every system call goes through V4l2Io, so the driver runs unchanged against the kernel or
// against an emulated device (sim/src/v4l2_device.h) that follows the V4L2 specification.
// V4L2 cameras free-run; a software-trigger capture returns the first frame whose exposure
// began after the call, and a settings change is followed by `settle_frames` dropped frames
// (UVC applies controls a frame or two late).
#pragma once

#include <poll.h>
#include <sys/types.h>

#include <memory>
#include <string>

#include "toile/drivers/registry.h"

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

Result<V4l2CameraOptions> ReadV4l2CameraOptions(const ConfigNode& section);

// Registers the "v4l2" camera (on the kernel's system calls).
Status RegisterV4l2Drivers(DeviceRegistry& registry);

}  // namespace toile::drivers
