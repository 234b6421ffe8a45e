// Simulated devices implementing the drivers interfaces over one shared SimWorld, with fault
// hooks. Registered under the driver name "sim":
//
//   camera:    {driver: sim, rig: sim-rig.yaml, serial: SIM-CAM-1, faults: {drop_every_n: 50}}
//   projector: {driver: sim, rig: sim-rig.yaml}
//   arm:       {driver: sim, rig: sim-rig.yaml}
//
// A relative `rig` path is taken from the directory of the file the section was read from.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>

#include "toile/drivers/registry.h"
#include "toile/sim/world.h"

namespace toile::sim {

struct SimDeviceOptions {
  std::string driver;
  std::string rig;  // the simulated rig's file
  std::string serial = "SIM-0001";
  SimFaults faults;

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v.Required("rig", rig);
    v("serial", serial);
    v("faults", faults);
  }
  Status Validate() const;
};

// Counts a device's operations and decides which ones fault.
class FaultInjector {
 public:
  FaultInjector(SimFaults faults, std::string device)
      : faults_(faults), device_(std::move(device)) {}
  void set_faults(const SimFaults& faults);
  SimFaults faults() const;
  // Counts one operation; kDisconnected once the device has vanished.
  Status Operation(std::string_view what);
  // Whether the n-th (current) operation is hit by a fault that fires every `every` operations.
  bool Every(int every) const { return every > 0 && count_ % every == 0; }
  bool Reconnect();  // true when the device is back
  // Polls Reconnect until the device is back, the timeout passes or `stop` is requested.
  Status WaitForReconnect(drivers::Milliseconds timeout, const std::stop_token& stop,
                          std::string_view device);
  uint64_t count() const { return count_; }

 private:
  mutable std::mutex mutex_;
  SimFaults faults_;
  std::string device_;
  uint64_t count_ = 0;
  bool gone_ = false;
  Clock::time_point gone_since_;
};

// What every simulated device shares: its identity, its fault injector, its health check and
// reconnection. `kind` is "camera", "projector" or "light arm".
template <typename Interface>
class SimDevice : public Interface {
 public:
  drivers::DeviceIdentity Identity() const override {
    return {"sim", "Toile", std::string("simulated ") + kind_, options_.serial, options_.rig};
  }
  Status CheckHealth() override { return faults_.Operation("health check"); }
  Status Reconnect(drivers::Milliseconds timeout, std::stop_token stop = {}) override {
    return faults_.WaitForReconnect(timeout, stop, Describe());
  }
  FaultInjector& faults() { return faults_; }

 protected:
  SimDevice(std::shared_ptr<SimWorld> world, SimDeviceOptions options, const char* kind)
      : world_(std::move(world)),
        options_(std::move(options)),
        kind_(kind),
        faults_(options_.faults, fmt::format("sim {} {}", kind, options_.serial)) {}
  std::string Describe() const { return Identity().Describe(kind_); }

  std::shared_ptr<SimWorld> world_;
  SimDeviceOptions options_;
  const char* kind_;
  FaultInjector faults_;
};

class SimCamera : public SimDevice<drivers::Camera> {
 public:
  SimCamera(std::shared_ptr<SimWorld> world, SimDeviceOptions options);

  drivers::CameraCapabilities Capabilities() const override;
  Result<drivers::CaptureSettings> Configure(const drivers::CaptureSettings& wanted) override;
  drivers::CaptureSettings Settings() const override;
  Result<drivers::Frame> Capture(drivers::Milliseconds timeout, std::stop_token stop = {}) override;
  Result<int> FlushStale() override;

 private:
  mutable std::mutex mutex_;
  drivers::CaptureSettings settings_;
  uint64_t sequence_ = 0;
  Clock::time_point last_frame_;
};

class SimProjector : public SimDevice<drivers::Projector> {
 public:
  SimProjector(std::shared_ptr<SimWorld> world, SimDeviceOptions options);

  drivers::ProjectorCapabilities Capabilities() const override;
  Status Prepare(const drivers::PatternSequence& sequence, drivers::Milliseconds timeout) override;
  Status Show(int index, drivers::Milliseconds timeout, std::stop_token stop = {}) override;
  Status ShowSolid(uint8_t level, drivers::Milliseconds timeout) override;
  Status SetTriggerOutput(drivers::TriggerMode mode) override;
  std::optional<int> Showing() const override;

 private:
  mutable std::mutex mutex_;
  drivers::PatternSequence sequence_;
  std::optional<int> showing_;
};

class SimLightArm : public SimDevice<drivers::LightArm> {
 public:
  SimLightArm(std::shared_ptr<SimWorld> world, SimDeviceOptions options);

  drivers::ArmLimits Limits() const override;
  Status Home(drivers::Milliseconds timeout, std::stop_token stop = {}) override;
  Status MoveTo(const drivers::ArmPosition& target, drivers::Milliseconds timeout,
                std::stop_token stop = {}) override;
  Result<drivers::ArmStatus> GetStatus() override;
  Status SetLamp(bool on, double intensity) override;
  Status Stop() override;
  Status EmergencyStop() override;
  Status ClearEmergencyStop() override;

 private:
  Status WaitSettled(drivers::Milliseconds timeout, std::stop_token stop, std::string_view what);

  std::atomic<bool> estopped_{false};
  std::atomic<bool> homed_{false};
};

// Registers the "sim" camera, projector and light arm; devices opened from the same rig file
// share one world from `pool`.
Status RegisterSimDrivers(drivers::DeviceRegistry& registry,
                          const std::shared_ptr<SimWorldPool>& pool);

}  // namespace toile::sim
