#include "toile/daemon/notify.h"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstdlib>
#include <cstring>

namespace toile::daemon {

SystemdNotifier SystemdNotifier::FromEnvironment() {
  SystemdNotifier n;
  if (const char* socket = std::getenv("NOTIFY_SOCKET")) n.socket_ = socket;
  const char* usec = std::getenv("WATCHDOG_USEC");
  const char* pid = std::getenv("WATCHDOG_PID");
  uint64_t value = 0, owner = 0;
  if (usec && std::from_chars(usec, usec + std::strlen(usec), value).ec == std::errc() &&
      value > 0 &&
      (!pid || (std::from_chars(pid, pid + std::strlen(pid), owner).ec == std::errc() &&
                owner == static_cast<uint64_t>(getpid())))) {
    n.watchdog_ = std::chrono::microseconds(value);
  }
  return n;
}

Status SystemdNotifier::Send(std::string_view assignments) const {
  if (socket_.empty()) return Ok();
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (socket_.size() >= sizeof(address.sun_path) || (socket_[0] != '/' && socket_[0] != '@'))
    return MakeError(ErrorCode::kInvalidArgument, "NOTIFY_SOCKET '{}' is not a socket path",
                     socket_);
  std::memcpy(address.sun_path, socket_.data(), socket_.size());
  if (address.sun_path[0] == '@') address.sun_path[0] = '\0';  // the abstract namespace
  const socklen_t length = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + socket_.size());
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return MakeError(ErrorCode::kIo, "notify socket: {}", std::strerror(errno));
  const ssize_t sent = sendto(fd, assignments.data(), assignments.size(), MSG_NOSIGNAL,
                              reinterpret_cast<const sockaddr*>(&address), length);
  const int error = errno;
  close(fd);
  if (sent < 0)
    return MakeError(ErrorCode::kIo, "cannot notify systemd at '{}': {}", socket_,
                     std::strerror(error));
  return Ok();
}

}  // namespace toile::daemon
