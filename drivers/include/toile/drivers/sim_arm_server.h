// toile-sim-arm: a Modbus server (libmodbus) that behaves as the light arm's controller with
// the same register map as the driver (docs/register-map.md): motion with speed, acceleration
// and settle time, homing, limits, e-stop, lamp; and fault injection for the reliability tests.
// It serves TCP (several clients at once) or RTU on a serial line (a socat pty in tests).
//
//   auto server = SimArmServer::ListenTcp(options, "127.0.0.1", 0);   // 0: any free port
//   (*server)->Start();   ... (*server)->port() ...   (*server)->Shutdown();
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "toile/drivers/arm_motion.h"
#include "toile/drivers/modbus_arm.h"

typedef struct _modbus modbus_t;

struct _modbus_mapping_t;

namespace toile::drivers {

// Each request is faulted with probability `rate`, by one of the enabled kinds, drawn at random.
struct SimArmFaults {
  double rate = 0;
  uint64_t seed = 1;
  bool exception = true;  // reply "server busy" and do nothing
  bool delay = true;      // act, but reply after `delay_ms` (past the client's timeout)
  bool drop = true;       // close the connection (RTU: stay silent), having acted half the time
  double delay_ms = 300;
  bool stuck_busy = false;  // the busy bit never clears after a move

  template <typename V>
  void Fields(V& v) {
    v("rate", rate);
    v("seed", seed);
    v("exception", exception);
    v("delay", delay);
    v("drop", drop);
    v("delay_ms", delay_ms);
    v("stuck_busy", stuck_busy);
  }
  Status Validate() const;
};

struct SimArmServerOptions {
  ArmRegisterMap map;
  ArmMotionProfile motion;
  ArmLimits limits{-180, 180, 0, 90};
  ArmPosition home{0, 90};
  ArmPosition start{0, 45};  // where the arm stands at power-on (not homed)
  SimArmFaults faults;

  template <typename V>
  void Fields(V& v) {
    v("map", map);
    v("motion", motion);
    v("limits", limits);
    v("home", home);
    v("start", start);
    v("faults", faults);
  }
  Status Validate() const;
};

// What the simulated controller does, for whoever models the arm's effect (the simulated rig's
// lamp follows it in `toile demo`). Called under the server's lock: keep them short.
struct SimArmListener {
  std::function<void(const ArmPosition& target)> move;  // a move or homing started
  std::function<void()> stop;                           // stopped or emergency-stopped
  std::function<void(bool on, double intensity)> lamp;  // the lamp changed
};

class SimArmServer {
 public:
  static Result<std::unique_ptr<SimArmServer>> ListenTcp(SimArmServerOptions options,
                                                         const std::string& host, int port);
  static Result<std::unique_ptr<SimArmServer>> OpenRtu(SimArmServerOptions options,
                                                       const std::string& device, int baud = 19200,
                                                       char parity = 'N');
  ~SimArmServer();

  // Serves on a thread until Shutdown (or destruction).
  void Start();
  // Serves on the calling thread until `stop` is requested.
  void Run(std::stop_token stop);
  void Shutdown();

  int port() const { return port_; }  // TCP: the port it listens on
  void SetFaults(const SimArmFaults& faults);
  void SetListener(SimArmListener listener);

  // A command the server acted on (each sequence number at most once).
  struct Executed {
    uint16_t sequence = 0;
    uint16_t command = 0;
    ArmPosition target;
    bool accepted = false;  // false: refused with a fault code
  };
  struct Stats {
    uint64_t requests = 0;
    uint64_t exceptions = 0, delays = 0, drops = 0;  // faults injected
    uint64_t connections = 0;                        // TCP connections accepted
    uint64_t duplicates = 0;  // commands repeated with a sequence already taken
  };
  std::vector<Executed> Log() const;
  Stats GetStats() const;
  ArmPosition Position() const;

 private:
  SimArmServer(SimArmServerOptions options, modbus_t* ctx, bool tcp);
  enum class Fault { kNone, kException, kDelay, kDrop };
  Fault DrawFault();
  // Answers one request on the context's current socket; false when the connection is to close.
  bool Handle(const uint8_t* query, int length);
  void UpdateInputs(ArmMotion::Clock::time_point now);
  // Applies a write request to the registers without replying (a reply lost on the way).
  void ApplyWrite(const uint8_t* query, int length);
  void AfterWrite(const uint8_t* query, int length);
  void Execute(uint16_t sequence, uint16_t command);
  void RunTcp(const std::stop_token& stop);
  void RunRtu(const std::stop_token& stop);

  SimArmServerOptions options_;
  modbus_t* ctx_;
  bool tcp_;
  int listen_fd_ = -1;
  int port_ = 0;
  _modbus_mapping_t* mapping_ = nullptr;
  mutable std::mutex mutex_;
  ArmMotion motion_;
  std::mt19937_64 random_;
  bool homed_ = false, homing_ = false, estopped_ = false, moved_ = false;
  SimArmListener listener_;
  std::optional<std::pair<bool, double>> lamp_told_;  // the lamp as the listener last heard it
  uint16_t accepted_ = 0, fault_code_ = 0;
  std::vector<Executed> log_;
  Stats stats_;
  std::jthread thread_;
};

}  // namespace toile::drivers
