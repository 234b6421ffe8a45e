// systemd's notify protocol (sd_notify(3)) for a Type=notify service: newline-separated
// assignments in one datagram to the AF_UNIX socket named by $NOTIFY_SOCKET (a path, or an
// abstract name written with a leading '@'). READY=1 once the API listens, STATUS=... as the
// work goes, WATCHDOG=1 while the daemon makes progress, STOPPING=1 on the way out. Without
// $NOTIFY_SOCKET (not started by systemd) every call does nothing.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <string_view>

#include "toile/core/error.h"

namespace toile::daemon {

class SystemdNotifier {
 public:
  // From $NOTIFY_SOCKET, $WATCHDOG_USEC and $WATCHDOG_PID (the watchdog is ours only when the
  // pid is ours or unset).
  static SystemdNotifier FromEnvironment();

  bool active() const { return !socket_.empty(); }
  Status Send(std::string_view assignments) const;
  // How often systemd expects WATCHDOG=1; none when it does not watch.
  std::optional<std::chrono::microseconds> watchdog() const { return watchdog_; }

 private:
  std::string socket_;
  std::optional<std::chrono::microseconds> watchdog_;
};

}  // namespace toile::daemon
