// What a camera driver's Reconnect does: under its lock, close the device and open it again
// (closing again when that fails), counting each success; retried with backoff until `timeout`.
#pragma once

#include <functional>
#include <mutex>

#include "toile/core/log.h"
#include "toile/drivers/device.h"

namespace toile::drivers {

inline Status ReopenWithBackoff(const std::string& device, Milliseconds timeout,
                                const std::stop_token& stop, double initial_ms, double max_ms,
                                std::mutex& mutex, const std::function<void()>& close,
                                const std::function<Status()>& open, uint64_t& reconnects) {
  return RetryWithBackoff(device, timeout, stop, initial_ms, max_ms, [&]() -> Status {
    std::lock_guard lock(mutex);
    close();
    if (Status opened = open(); !opened) {
      close();
      return opened;
    }
    ++reconnects;
    Logger("drivers")->info("{}: reconnected", device);
    return Ok();
  });
}

}  // namespace toile::drivers
