// What every device shares: an identity for messages, a health check, and reconnection.
// Every operation that can fail returns Status/Result; every call that waits on the device
// (a capture, a move, an upload) takes a timeout and a std::stop_token through which another
// thread cancels it (ErrorCode::kCancelled). The other calls are single request/replies bounded
// by the driver's configured I/O timeout.
#pragma once

#include <chrono>
#include <functional>
#include <stop_token>
#include <string>

#include "toile/core/config.h"
#include "toile/core/error.h"

namespace toile::drivers {

using Milliseconds = std::chrono::milliseconds;

struct DeviceIdentity {
  std::string driver;  // registry name: "sim", "aravis", "v4l2", "lightcrafter", "modbus-tcp"...
  std::string vendor;
  std::string model;
  std::string serial;
  std::string address;  // where it is reached: "127.0.0.1:3956", "/dev/video0", "usb 1-2"

  // "aravis camera Aravis Fake (serial GV01) at 127.0.0.1", for error messages and logs.
  std::string Describe(std::string_view kind) const;
};

enum class TriggerMode { kFreeRun, kSoftware, kHardware };

}  // namespace toile::drivers

template <>
struct toile::EnumNames<toile::drivers::TriggerMode> {
  static constexpr std::pair<toile::drivers::TriggerMode, std::string_view> kValues[] = {
      {toile::drivers::TriggerMode::kFreeRun, "free-run"},
      {toile::drivers::TriggerMode::kSoftware, "software"},
      {toile::drivers::TriggerMode::kHardware, "hardware"}};
};

namespace toile::drivers {

class Device {
 public:
  virtual ~Device() = default;
  virtual DeviceIdentity Identity() const = 0;
  // A cheap round trip that proves the device still answers; kDisconnected when it is gone.
  virtual Status CheckHealth() = 0;
  // Closes and reopens the device, then applies the settings it had. kDisconnected while it is
  // still absent, so callers retry with backoff.
  virtual Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) = 0;
};

// A configured time in milliseconds as a duration (whole milliseconds), and a sleep of one.
inline Milliseconds ToMilliseconds(double ms) { return Milliseconds(static_cast<int64_t>(ms)); }
void SleepMilliseconds(double ms);

// Helpers for drivers: the error a cancelled or timed-out blocking call returns.
Error CancelledError(std::string_view device, std::string_view operation);
Error TimeoutError(std::string_view device, std::string_view operation, Milliseconds timeout);

// Calls `attempt` until it succeeds, `timeout` passes or `stop` is requested, sleeping between
// tries for a backoff that doubles from `initial_ms` up to `max_ms`. The error (kDisconnected)
// names the device and the last attempt's error.
Status RetryWithBackoff(std::string_view device, Milliseconds timeout, const std::stop_token& stop,
                        double initial_ms, double max_ms, const std::function<Status()>& attempt);

}  // namespace toile::drivers
