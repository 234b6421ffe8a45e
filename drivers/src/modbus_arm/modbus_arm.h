// The Modbus light arm driver, the class behind its registered factory. Only the driver's
// sources and the tests include it; everything else opens the device through the
// registry (toile/drivers/modbus_arm.h).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "toile/drivers/light_arm.h"
#include "toile/drivers/modbus_arm.h"

typedef struct _modbus modbus_t;

namespace toile::drivers {

struct ModbusArmStats {
  uint64_t requests = 0;            // request/reply exchanges attempted
  uint64_t retries = 0;             // requests repeated after an error
  uint64_t timeouts = 0;            // no reply, or a reply that did not check out
  uint64_t exceptions = 0;          // Modbus exception replies (busy, acknowledge)
  uint64_t connection_errors = 0;   // the connection dropped or refused
  uint64_t reconnects = 0;          // connections rebuilt after the first
  uint64_t duplicates_avoided = 0;  // commands found already taken when re-sent
};

class ModbusLightArm : public LightArm {
 public:
  // Connects and reads the arm's state; an error names the arm and what to check.
  static Result<std::unique_ptr<ModbusLightArm>> Open(ModbusArmOptions options, ArmRegisterMap map);
  ~ModbusLightArm() override;

  DeviceIdentity Identity() const override;
  Status CheckHealth() override;
  Status Reconnect(Milliseconds timeout, std::stop_token stop = {}) override;

  ArmLimits Limits() const override { return options_.limits; }
  Status Home(Milliseconds timeout, std::stop_token stop = {}) override;
  Status MoveTo(const ArmPosition& target, Milliseconds timeout,
                std::stop_token stop = {}) override;
  Result<ArmStatus> GetStatus() override;
  Status SetLamp(bool on, double intensity) override;
  Status Stop() override;
  Status EmergencyStop() override;
  Status ClearEmergencyStop() override;
  // Clears a latched fault (a refused target, a move before homing).
  Status ClearFault();

  ModbusArmStats Stats() const;
  const ArmRegisterMap& register_map() const { return map_; }

 private:
  ModbusLightArm(ModbusArmOptions options, ArmRegisterMap map);
  struct Raw;  // the input registers as read
  Status ConnectLocked(bool counted);
  void DisconnectLocked();
  // One exchange, repeated on errors that may pass; `what` names it in errors.
  template <typename F>
  Status Request(std::string_view what, F&& exchange, int attempts);
  Status WriteHolding(std::string_view what, const std::vector<std::pair<int, uint16_t>>& values,
                      int attempts);
  Result<Raw> ReadInputs(int attempts);
  // Sends a command with a fresh sequence number; Ok once the arm has taken it.
  Status Command(std::string_view what, int code,
                 const std::vector<std::pair<int, uint16_t>>& extra, int attempts);
  Status WaitUntil(std::string_view what, const ArmPosition* target, Milliseconds timeout,
                   const std::stop_token& stop);
  ArmStatus ToStatus(const Raw& raw) const;
  std::string Describe() const;

  ModbusArmOptions options_;
  ArmRegisterMap map_;
  mutable std::mutex mutex_;
  modbus_t* ctx_ = nullptr;
  bool connected_ = false;
  int consecutive_errors_ = 0;
  double backoff_ms_ = 0;
  uint16_t sequence_ = 0;  // the last sequence number sent
  double lamp_intensity_ = 0;
  ModbusArmStats stats_;
};

}  // namespace toile::drivers
