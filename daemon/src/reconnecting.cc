#include "toile/daemon/reconnecting.h"

#include "toile/core/log.h"

namespace toile::daemon {

Status Recovery::Reconnect(drivers::Device& device, std::string_view what,
                           const std::stop_token& stop) {
  const std::string name = device.Identity().Describe("device");
  Logger("daemon.devices")
      ->warn("{}: gone during {}; waiting up to {} ms for it to come back", name, what,
             options_.reconnect_timeout_ms);
  const auto timeout = drivers::ToMilliseconds(options_.reconnect_timeout_ms);
  // Stopped by the caller's token or by the emergency stop, whichever comes first.
  std::stop_source either;
  std::stop_callback by_caller(stop, [&] { either.request_stop(); });
  std::stop_callback by_estop(preempt_.get_token(), [&] { either.request_stop(); });
  if (Status back = device.Reconnect(timeout, either.get_token()); !back) {
    return std::unexpected(back.error().WithContext(fmt::format("{} gone during {}", name, what)));
  }
  ++reconnects_;
  Logger("daemon.devices")->info("{}: back; {} again", name, what);
  return Ok();
}

Status Recovery::EnsureHealthy(drivers::Device& device, std::string_view kind,
                               const std::stop_token& stop) {
  Status health = device.CheckHealth();
  if (health) return Ok();
  if (health.error().code() != ErrorCode::kDisconnected) {
    return std::unexpected(health.error().WithContext(fmt::format("health check of the {}", kind)));
  }
  return Reconnect(device, fmt::format("the health check of the {}", kind), stop);
}

Result<drivers::CaptureSettings> ReconnectingCamera::Configure(
    const drivers::CaptureSettings& wanted) {
  return recovery_->Run(*camera_, "configure", {}, [&] { return camera_->Configure(wanted); });
}

Result<drivers::Frame> ReconnectingCamera::Capture(drivers::Milliseconds timeout,
                                                   std::stop_token stop) {
  return recovery_->Run(*camera_, "capture", stop, [&] { return camera_->Capture(timeout, stop); });
}

Result<int> ReconnectingCamera::FlushStale() {
  return recovery_->Run(*camera_, "flush", {}, [&] { return camera_->FlushStale(); });
}

Status ReconnectingProjector::Prepare(const drivers::PatternSequence& sequence,
                                      drivers::Milliseconds timeout) {
  return recovery_->Run(*projector_, "prepare", {},
                        [&] { return projector_->Prepare(sequence, timeout); });
}

Status ReconnectingProjector::Show(int index, drivers::Milliseconds timeout, std::stop_token stop) {
  return recovery_->Run(*projector_, "show", stop,
                        [&] { return projector_->Show(index, timeout, stop); });
}

Status ReconnectingProjector::ShowSolid(uint8_t level, drivers::Milliseconds timeout) {
  return recovery_->Run(*projector_, "show solid", {},
                        [&] { return projector_->ShowSolid(level, timeout); });
}

Status ReconnectingProjector::SetTriggerOutput(drivers::TriggerMode mode) {
  return recovery_->Run(*projector_, "trigger output", {},
                        [&] { return projector_->SetTriggerOutput(mode); });
}

Status ReconnectingLightArm::Home(drivers::Milliseconds timeout, std::stop_token stop) {
  return recovery_->Run(*arm_, "homing", stop, [&] { return arm_->Home(timeout, stop); });
}

Status ReconnectingLightArm::MoveTo(const drivers::ArmPosition& target,
                                    drivers::Milliseconds timeout, std::stop_token stop) {
  return recovery_->Run(*arm_, "move", stop, [&] { return arm_->MoveTo(target, timeout, stop); });
}

Result<drivers::ArmStatus> ReconnectingLightArm::GetStatus() {
  return recovery_->Run(*arm_, "status", {}, [&] { return arm_->GetStatus(); });
}

Status ReconnectingLightArm::SetLamp(bool on, double intensity) {
  return recovery_->Run(*arm_, "lamp", {}, [&] { return arm_->SetLamp(on, intensity); });
}

}  // namespace toile::daemon
