// Devices that come back: each call that finds its device gone (kDisconnected) waits for the
// device to be reopened (Reconnect, with the driver's backoff; the driver re-applies its
// settings) and is made again, so a scan waits out an unplugged cable instead of failing. A
// frame is only ever taken by the call that returns it, so none is lost or taken twice.
#pragma once

#include <atomic>
#include <memory>
#include <stop_token>

#include "toile/daemon/config.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::daemon {

// What the three share: the recovery options and a count of reconnections.
class Recovery {
 public:
  explicit Recovery(RecoveryOptions options) : options_(options) {}
  // Makes `call` until it does not fail with kDisconnected, reconnecting `device` in between.
  template <typename F>
  auto Run(drivers::Device& device, std::string_view what, const std::stop_token& stop, F&& call)
      -> decltype(call());
  // A round trip to `device`; one that is gone is waited for and reopened.
  Status EnsureHealthy(drivers::Device& device, std::string_view kind, const std::stop_token& stop);
  uint64_t reconnects() const { return reconnects_; }
  // The emergency stop: from now on no call waits for a device to come back, and a reconnect
  // under way gives up at once.
  void Preempt() { preempt_.request_stop(); }
  bool preempted() const { return preempt_.stop_requested(); }

 private:
  Status Reconnect(drivers::Device& device, std::string_view what, const std::stop_token& stop);
  RecoveryOptions options_;
  std::atomic<uint64_t> reconnects_{0};
  std::stop_source preempt_;
};

template <typename F>
auto Recovery::Run(drivers::Device& device, std::string_view what, const std::stop_token& stop,
                   F&& call) -> decltype(call()) {
  for (int attempt = 0;; ++attempt) {
    auto result = call();
    if (result || result.error().code() != ErrorCode::kDisconnected ||
        attempt >= options_.reconnects_per_call || preempted()) {
      return result;
    }
    if (Status back = Reconnect(device, what, stop); !back) return std::unexpected(back.error());
  }
}

class ReconnectingCamera : public drivers::Camera {
 public:
  ReconnectingCamera(std::unique_ptr<drivers::Camera> camera, std::shared_ptr<Recovery> recovery)
      : camera_(std::move(camera)), recovery_(std::move(recovery)) {}
  drivers::DeviceIdentity Identity() const override { return camera_->Identity(); }
  Status CheckHealth() override { return camera_->CheckHealth(); }
  Status Reconnect(drivers::Milliseconds timeout, std::stop_token stop) override {
    return camera_->Reconnect(timeout, stop);
  }
  drivers::CameraCapabilities Capabilities() const override { return camera_->Capabilities(); }
  Result<drivers::CaptureSettings> Configure(const drivers::CaptureSettings& wanted) override;
  drivers::CaptureSettings Settings() const override { return camera_->Settings(); }
  Result<drivers::Frame> Capture(drivers::Milliseconds timeout, std::stop_token stop) override;
  Result<int> FlushStale() override;

 private:
  std::unique_ptr<drivers::Camera> camera_;
  std::shared_ptr<Recovery> recovery_;
};

class ReconnectingProjector : public drivers::Projector {
 public:
  ReconnectingProjector(std::unique_ptr<drivers::Projector> projector,
                        std::shared_ptr<Recovery> recovery)
      : projector_(std::move(projector)), recovery_(std::move(recovery)) {}
  drivers::DeviceIdentity Identity() const override { return projector_->Identity(); }
  Status CheckHealth() override { return projector_->CheckHealth(); }
  Status Reconnect(drivers::Milliseconds timeout, std::stop_token stop) override {
    return projector_->Reconnect(timeout, stop);
  }
  drivers::ProjectorCapabilities Capabilities() const override {
    return projector_->Capabilities();
  }
  Status Prepare(const drivers::PatternSequence& sequence, drivers::Milliseconds timeout) override;
  Status Show(int index, drivers::Milliseconds timeout, std::stop_token stop) override;
  Status ShowSolid(uint8_t level, drivers::Milliseconds timeout) override;
  Status SetTriggerOutput(drivers::TriggerMode mode) override;
  std::optional<int> Showing() const override { return projector_->Showing(); }

 private:
  std::unique_ptr<drivers::Projector> projector_;
  std::shared_ptr<Recovery> recovery_;
};

class ReconnectingLightArm : public drivers::LightArm {
 public:
  ReconnectingLightArm(std::unique_ptr<drivers::LightArm> arm, std::shared_ptr<Recovery> recovery)
      : arm_(std::move(arm)), recovery_(std::move(recovery)) {}
  drivers::DeviceIdentity Identity() const override { return arm_->Identity(); }
  Status CheckHealth() override { return arm_->CheckHealth(); }
  Status Reconnect(drivers::Milliseconds timeout, std::stop_token stop) override {
    return arm_->Reconnect(timeout, stop);
  }
  drivers::ArmLimits Limits() const override { return arm_->Limits(); }
  Status Home(drivers::Milliseconds timeout, std::stop_token stop) override;
  Status MoveTo(const drivers::ArmPosition& target, drivers::Milliseconds timeout,
                std::stop_token stop) override;
  Result<drivers::ArmStatus> GetStatus() override;
  Status SetLamp(bool on, double intensity) override;
  Status Stop() override { return arm_->Stop(); }
  Status EmergencyStop() override { return arm_->EmergencyStop(); }  // never waits for a reconnect
  Status ClearEmergencyStop() override { return arm_->ClearEmergencyStop(); }

 private:
  std::unique_ptr<drivers::LightArm> arm_;
  std::shared_ptr<Recovery> recovery_;
};

}  // namespace toile::daemon
