// Modbus TCP replies to the light arm's driver, from a fake server on loopback that answers
// each request with the fuzzer's bytes (its first byte says whether the reply's MBAP header is
// patched to match the request, so that libmodbus reads the PDU). The property: a status read
// either fails with an error or gives a finite position, an intensity in [0, 1] and flags; no
// reply makes the driver hang past its timeouts.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <thread>

#include "fuzz.h"
#include "modbus_arm/modbus_arm.h"

using toile::fuzz::Require;
using namespace toile::drivers;

namespace {

class FakeServer {
 public:
  FakeServer() {
    listener_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const int yes = 1;
    setsockopt(listener_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    Require(listener_ >= 0 &&
                bind(listener_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0 &&
                listen(listener_, 4) == 0,
            "the fake Modbus server's loopback listener");
    socklen_t size = sizeof address;
    getsockname(listener_, reinterpret_cast<sockaddr*>(&address), &size);
    port_ = ntohs(address.sin_port);
    std::thread([this] { Serve(); }).detach();
  }
  int port() const { return port_; }
  void SetReply(const uint8_t* data, size_t size) {
    std::lock_guard lock(mutex_);
    reply_.assign(data, data + size);
  }

 private:
  void Serve() {
    for (;;) {
      const int fd = accept4(listener_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd < 0) continue;
      uint8_t request[260];
      for (;;) {
        const ssize_t n = recv(fd, request, sizeof request, 0);
        if (n < 7) break;
        std::vector<uint8_t> reply;
        {
          std::lock_guard lock(mutex_);
          reply = reply_;
        }
        if (!reply.empty() && (reply[0] & 1) && reply.size() >= 8) {
          std::memcpy(reply.data() + 1, request, 4);  // transaction id, protocol
          reply[7] = request[6];                      // unit id
        }
        if (!reply.empty() && send(fd, reply.data() + 1, reply.size() - 1, MSG_NOSIGNAL) < 0) break;
      }
      close(fd);
    }
  }
  int listener_ = -1, port_ = 0;
  std::mutex mutex_;
  std::vector<uint8_t> reply_;
};

FakeServer& Server() {
  static FakeServer* server = [] {
    (void)toile::fuzz::Scratch();  // logs off
    return new FakeServer();
  }();
  return *server;
}

ModbusLightArm* Arm() {
  static std::unique_ptr<ModbusLightArm> arm = [] {
    ModbusArmOptions options;
    options.driver = "modbus-tcp";
    options.port = Server().port();
    options.response_timeout_ms = 20;
    options.byte_timeout_ms = 5;
    options.attempts = 1;
    options.reconnect_after_errors = 1;
    options.backoff_initial_ms = 1;
    options.backoff_max_ms = 1;
    // Opening reads the arm once: answer it with a plausible status first.
    const uint8_t status[] = {1, 0, 0, 0, 0, 0, 13, 1, 4, 10, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0};
    Server().SetReply(status, sizeof status);
    auto opened = ModbusLightArm::Open(options, ArmRegisterMap{});
    return opened ? std::move(*opened) : nullptr;
  }();
  return arm.get();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ModbusLightArm* arm = Arm();
  if (!arm) return 0;  // the first reply did not open it; nothing to fuzz
  Server().SetReply(data, size);
  const auto start = std::chrono::steady_clock::now();
  auto status = arm->GetStatus();
  Require(std::chrono::steady_clock::now() - start < std::chrono::seconds(2),
          "a reply cannot hold the driver past its timeouts");
  if (!status) return 0;
  Require(
      std::isfinite(status->position.azimuth_deg) && std::isfinite(status->position.elevation_deg),
      "a finite position");
  Require(status->lamp_intensity >= 0 && status->lamp_intensity <= 1, "an intensity in [0, 1]");
  return 0;
}
