// The camera interface. Implementations: sim (simulated rig), aravis (GigE/USB3 Vision),
// v4l2 (UVC and other V4L2 devices), replay (recorded sessions).
#pragma once

#include <cstdint>
#include <vector>

#include "toile/core/image.h"
#include "toile/drivers/device.h"

namespace toile::drivers {

// Sensor formats. Mono frames arrive as one channel (u8 for 8-bit, u16 holding the low
// `bit_depth` bits otherwise); Bayer formats are debayered to RGB; YUYV and MJPEG arrive as RGB u8.
enum class PixelFormat {
  kMono8,
  kMono12,
  kMono16,
  kBayerRG8,
  kBayerRG12,
  kBayerRG16,
  kYuyv,
  kMjpeg
};

}  // namespace toile::drivers

template <>
struct toile::EnumNames<toile::drivers::PixelFormat> {
  using F = toile::drivers::PixelFormat;
  static constexpr std::pair<F, std::string_view> kValues[] = {
      {F::kMono8, "Mono8"},       {F::kMono12, "Mono12"},       {F::kMono16, "Mono16"},
      {F::kBayerRG8, "BayerRG8"}, {F::kBayerRG12, "BayerRG12"}, {F::kBayerRG16, "BayerRG16"},
      {F::kYuyv, "YUYV"},         {F::kMjpeg, "MJPEG"}};
};

namespace toile::drivers {

int BitDepth(PixelFormat format);
bool IsBayer(PixelFormat format);

struct CaptureSettings {
  double exposure_us = 10000;
  double gain_db = 0;
  PixelFormat pixel_format = PixelFormat::kMono16;
  TriggerMode trigger = TriggerMode::kSoftware;

  template <typename V>
  void Fields(V& v) {
    v("exposure_us", exposure_us);
    v("gain_db", gain_db);
    v("pixel_format", pixel_format);
    v("trigger", trigger);
  }
  Status Validate() const;
};

struct CameraCapabilities {
  int width = 0;
  int height = 0;
  std::vector<PixelFormat> pixel_formats;
  double exposure_min_us = 0, exposure_max_us = 0;
  double gain_min_db = 0, gain_max_db = 0;
  std::vector<TriggerMode> trigger_modes;

  // Whether `settings` can be applied as they are; the error names the setting and the range.
  Status Supports(const CaptureSettings& settings) const;
};

struct Frame {
  uint64_t sequence = 0;            // the driver's frame counter since the camera was opened
  uint64_t device_frame_id = 0;     // the camera's own frame id (GigE block id); 0 when it has none
  int64_t device_timestamp_ns = 0;  // the camera's clock
  int64_t host_timestamp_ns = 0;    // steady clock on the host when the frame arrived
  CaptureSettings settings;         // the settings it was taken with
  int bit_depth = 16;               // significant bits in each value
  // False when the transport reported missing data (lost packets, a torn buffer): the frame
  // arrived, but its content is not to be trusted.
  bool complete = true;
  // True when the driver interpolated the colours from an RGGB mosaic: each pixel's own sample
  // is then its channel (x & 1) + (y & 1), and the other two are its neighbours'.
  bool debayered = false;
  AnyImage image;
};

class Camera : public Device {
 public:
  virtual CameraCapabilities Capabilities() const = 0;
  // Applies settings; returns what the device actually applied (exposure quantised, etc.).
  virtual Result<CaptureSettings> Configure(const CaptureSettings& wanted) = 0;
  virtual CaptureSettings Settings() const = 0;
  // One frame. With a software trigger this triggers and waits; in free-run or hardware
  // trigger mode it returns the next frame to arrive. kTimeout past `timeout`.
  virtual Result<Frame> Capture(Milliseconds timeout, std::stop_token stop = {}) = 0;
  // Drops frames already queued, so the next Capture shows the scene as it is now (after a
  // pattern or light change). Returns how many were dropped.
  virtual Result<int> FlushStale() = 0;
};

}  // namespace toile::drivers
