#include "toile/sim/devices.h"

#include <thread>

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::sim {
namespace {

using drivers::Milliseconds;
constexpr auto kPoll = std::chrono::milliseconds(5);

Status WaitOut(Milliseconds timeout, const std::stop_token& stop, std::string_view device,
               std::string_view what) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (stop.stop_requested()) return std::unexpected(drivers::CancelledError(device, what));
    std::this_thread::sleep_for(kPoll);
  }
  return std::unexpected(drivers::TimeoutError(device, what, timeout));
}

drivers::PixelFormat FormatFor(const SensorOptions& sensor, int bits) {
  using F = drivers::PixelFormat;
  if (sensor.color) return bits <= 8 ? F::kBayerRG8 : bits <= 12 ? F::kBayerRG12 : F::kBayerRG16;
  return bits <= 8 ? F::kMono8 : bits <= 12 ? F::kMono12 : F::kMono16;
}

}  // namespace

Status SimDeviceOptions::Validate() const {
  return Check()
      .NotEmpty("rig", rig)
      .NotEmpty("serial", serial)
      .Nested("faults", faults.Validate())
      .Done();
}

void FaultInjector::set_faults(const SimFaults& faults) {
  std::lock_guard lock(mutex_);
  faults_ = faults;
}

SimFaults FaultInjector::faults() const {
  std::lock_guard lock(mutex_);
  return faults_;
}

Status FaultInjector::Operation(std::string_view what) {
  std::lock_guard lock(mutex_);
  if (gone_) {
    return MakeError(ErrorCode::kDisconnected, "{}: {} failed: the device is gone (unplugged?)",
                     device_, what);
  }
  ++count_;
  if (faults_.disconnect_after > 0 && count_ == uint64_t(faults_.disconnect_after)) {
    gone_ = true;
    gone_since_ = Clock::now();
    Logger("sim")->warn("{}: fault injected: disconnected after {} operations", device_, count_);
    return MakeError(ErrorCode::kDisconnected, "{}: {} failed: the device is gone (unplugged?)",
                     device_, what);
  }
  return Ok();
}

Status FaultInjector::WaitForReconnect(Milliseconds timeout, const std::stop_token& stop,
                                       std::string_view device) {
  const auto deadline = Clock::now() + timeout;
  while (!Reconnect()) {
    if (stop.stop_requested()) return std::unexpected(drivers::CancelledError(device, "reconnect"));
    if (Clock::now() >= deadline) {
      return MakeError(ErrorCode::kDisconnected, "{}: still absent after {} ms", device,
                       timeout.count());
    }
    std::this_thread::sleep_for(kPoll);
  }
  return Ok();
}

bool FaultInjector::Reconnect() {
  std::lock_guard lock(mutex_);
  if (!gone_) return true;
  if (Clock::now() - gone_since_ <
      std::chrono::duration<double, std::milli>(faults_.reconnect_after_ms))
    return false;
  gone_ = false;
  faults_.disconnect_after = 0;  // it came back: it stays
  return true;
}

// --- camera ---------------------------------------------------------------------------------

SimCamera::SimCamera(std::shared_ptr<SimWorld> world, SimDeviceOptions options)
    : SimDevice(std::move(world), std::move(options), "camera") {
  settings_.exposure_us = 10000;
  settings_.pixel_format =
      FormatFor(world_->rig().camera.sensor, world_->rig().camera.sensor.bit_depth);
  settings_.trigger = drivers::TriggerMode::kSoftware;
}

drivers::CameraCapabilities SimCamera::Capabilities() const {
  const auto& cam = world_->rig().camera;
  drivers::CameraCapabilities caps;
  caps.width = cam.intrinsics.width;
  caps.height = cam.intrinsics.height;
  caps.pixel_formats = {FormatFor(cam.sensor, 8), FormatFor(cam.sensor, 12),
                        FormatFor(cam.sensor, 16)};
  caps.exposure_min_us = 10;
  caps.exposure_max_us = 10e6;
  caps.gain_min_db = 0;
  caps.gain_max_db = 24;
  caps.trigger_modes = {drivers::TriggerMode::kSoftware, drivers::TriggerMode::kFreeRun};
  return caps;
}

Result<drivers::CaptureSettings> SimCamera::Configure(const drivers::CaptureSettings& wanted) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("configure"));
  if (auto ok = Capabilities().Supports(wanted); !ok) {
    return std::unexpected(ok.error().WithContext(Describe()));
  }
  std::lock_guard lock(mutex_);
  settings_ = wanted;
  settings_.exposure_us = std::round(wanted.exposure_us);  // a 1 us exposure clock
  return settings_;
}

drivers::CaptureSettings SimCamera::Settings() const {
  std::lock_guard lock(mutex_);
  return settings_;
}

Result<drivers::Frame> SimCamera::Capture(Milliseconds timeout, std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("capture"));
  const std::string device = Describe();
  const SimFaults faults = faults_.faults();
  if (faults_.Every(faults.timeout_every_n) || faults_.Every(faults.drop_every_n)) {
    Logger("sim")->debug("{}: fault injected: capture {} lost", device, faults_.count());
    return std::unexpected(WaitOut(timeout, stop, device, "capture").error());
  }
  if (stop.stop_requested()) return std::unexpected(drivers::CancelledError(device, "capture"));
  drivers::CaptureSettings settings = Settings();
  const auto& rig = world_->rig();
  if (rig.camera.frame_interval_ms > 0) {
    const auto next =
        last_frame_ + std::chrono::duration<double, std::milli>(rig.camera.frame_interval_ms);
    std::this_thread::sleep_until(next);
  }
  // The pixel format sets the output depth.
  const SensorOptions sensor = rig.camera.sensor.AtDepth(drivers::BitDepth(settings.pixel_format));
  drivers::Frame frame;
  frame.image = world_->Capture(settings.exposure_us, settings.gain_db, sensor);
  // A mosaic is debayered, as the drivers deliver a Bayer camera's frames.
  frame.debayered = sensor.color && sensor.mosaic;
  if (const auto* raw = std::get_if<Image<uint8_t>>(&frame.image); raw && frame.debayered)
    frame.image = Debayer(raw->view());
  if (const auto* raw = std::get_if<Image<uint16_t>>(&frame.image); raw && frame.debayered)
    frame.image = Debayer(raw->view());
  frame.settings = settings;
  frame.bit_depth = sensor.bit_depth;
  {
    std::lock_guard lock(mutex_);
    frame.sequence = ++sequence_;
    last_frame_ = Clock::now();
  }
  frame.host_timestamp_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(last_frame_.time_since_epoch()).count();
  frame.device_timestamp_ns = frame.host_timestamp_ns;
  if (faults_.Every(faults.corrupt_every_n)) {
    // A torn buffer: the lower half is what the previous frame left (here: zeros).
    std::visit(
        [](auto& image) {
          auto view = image.view();
          for (int y = view.height() / 2; y < view.height(); ++y)
            for (auto& v : view.row_span(y)) v = 0;
        },
        frame.image);
    frame.complete = false;
    Logger("sim")->debug("{}: fault injected: frame {} torn", device, frame.sequence);
  }
  return frame;
}

Result<int> SimCamera::FlushStale() {
  TOILE_RETURN_IF_ERROR(faults_.Operation("flush"));
  return 0;  // frames are rendered at capture time: nothing is ever stale
}

// --- projector ------------------------------------------------------------------------------

SimProjector::SimProjector(std::shared_ptr<SimWorld> world, SimDeviceOptions options)
    : SimDevice(std::move(world), std::move(options), "projector") {}

drivers::ProjectorCapabilities SimProjector::Capabilities() const {
  const auto& p = world_->rig().projector.intrinsics;
  return {p.width, p.height, 0, {drivers::TriggerMode::kSoftware}};
}

Status SimProjector::Prepare(const drivers::PatternSequence& sequence, Milliseconds) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("prepare"));
  if (auto ok = drivers::ValidateSequence(Capabilities(), sequence); !ok) {
    return std::unexpected(ok.error().WithContext(Describe()));
  }
  std::lock_guard lock(mutex_);
  sequence_.id = sequence.id;
  sequence_.patterns.clear();
  for (const auto& p : sequence.patterns) sequence_.patterns.push_back(p.Clone());
  return Ok();
}

Status SimProjector::Show(int index, Milliseconds timeout, std::stop_token stop) {
  if (stop.stop_requested()) return std::unexpected(drivers::CancelledError(Describe(), "show"));
  TOILE_RETURN_IF_ERROR(faults_.Operation("show"));
  if (faults_.Every(faults_.faults().timeout_every_n)) {
    return WaitOut(timeout, stop, Describe(), "show");
  }
  std::lock_guard lock(mutex_);
  if (index < 0 || index >= int(sequence_.patterns.size())) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: pattern {} does not exist (sequence '{}' holds {})", Describe(), index,
                     sequence_.id, sequence_.patterns.size());
  }
  world_->SetProjection(std::make_shared<const Image<float>>(
      ProjectorEmission(sequence_.patterns[index].view(), world_->rig().projector)));
  showing_ = index;
  return Ok();
}

Status SimProjector::ShowSolid(uint8_t level, Milliseconds) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("show solid"));
  const auto& p = world_->rig().projector.intrinsics;
  if (level == 0) {
    world_->SetProjection(nullptr);  // black: only the leak through black pixels, below ambient
  } else {
    Image<uint8_t> solid(p.width, p.height, 1, level);
    world_->SetProjection(std::make_shared<const Image<float>>(
        ProjectorEmission(solid.view(), world_->rig().projector)));
  }
  std::lock_guard lock(mutex_);
  showing_.reset();
  return Ok();
}

Status SimProjector::SetTriggerOutput(drivers::TriggerMode mode) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("set trigger output"));
  if (mode == drivers::TriggerMode::kHardware) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: no hardware trigger line in the simulation; use software triggering",
                     Describe());
  }
  return Ok();
}

std::optional<int> SimProjector::Showing() const {
  std::lock_guard lock(mutex_);
  return showing_;
}

// --- light arm ------------------------------------------------------------------------------

SimLightArm::SimLightArm(std::shared_ptr<SimWorld> world, SimDeviceOptions options)
    : SimDevice(std::move(world), std::move(options), "light arm") {}

drivers::ArmLimits SimLightArm::Limits() const { return world_->rig().arm.limits; }

Status SimLightArm::WaitSettled(Milliseconds timeout, std::stop_token stop, std::string_view what) {
  const std::string device = Describe();
  if (faults_.Every(faults_.faults().timeout_every_n)) {
    auto waited = WaitOut(timeout, stop, device, what);
    world_->StopArm();
    return waited;
  }
  const auto deadline = Clock::now() + timeout;
  while (!world_->Arm().settled) {
    if (estopped_)
      return MakeError(ErrorCode::kDevice, "{}: {} interrupted by the emergency stop", device,
                       what);
    if (stop.stop_requested()) {
      world_->StopArm();
      return std::unexpected(drivers::CancelledError(device, what));
    }
    if (Clock::now() >= deadline) {
      world_->StopArm();
      return std::unexpected(drivers::TimeoutError(device, what, timeout));
    }
    std::this_thread::sleep_for(kPoll);
  }
  return Ok();
}

Status SimLightArm::Home(Milliseconds timeout, std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("home"));
  if (estopped_)
    return MakeError(ErrorCode::kDevice, "{}: emergency stop is engaged; clear it first",
                     Describe());
  world_->StartMove({0, Limits().elevation_max_deg});
  TOILE_RETURN_IF_ERROR(WaitSettled(timeout, stop, "home"));
  homed_ = true;
  return Ok();
}

Status SimLightArm::MoveTo(const drivers::ArmPosition& target, Milliseconds timeout,
                           std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("move"));
  const std::string device = Describe();
  if (auto ok = Limits().Contains(target); !ok)
    return std::unexpected(ok.error().WithContext(device));
  if (estopped_)
    return MakeError(ErrorCode::kDevice, "{}: emergency stop is engaged; clear it first", device);
  world_->StartMove(target);
  return WaitSettled(timeout, stop,
                     fmt::format("move to ({}, {}) deg", target.azimuth_deg, target.elevation_deg));
}

Result<drivers::ArmStatus> SimLightArm::GetStatus() {
  TOILE_RETURN_IF_ERROR(faults_.Operation("status"));
  const SimWorld::ArmState arm = world_->Arm();
  drivers::ArmStatus status;
  status.position = arm.position;
  status.busy = !arm.settled;
  status.homed = homed_;
  status.emergency_stopped = estopped_;
  status.lamp_on = world_->lamp_on();
  status.lamp_intensity = world_->lamp_intensity();
  return status;
}

Status SimLightArm::SetLamp(bool on, double intensity) {
  TOILE_RETURN_IF_ERROR(faults_.Operation("lamp"));
  if (!(intensity >= 0 && intensity <= 1)) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: lamp intensity {} is outside [0, 1]",
                     Describe(), intensity);
  }
  if (on && estopped_)
    return MakeError(ErrorCode::kDevice, "{}: emergency stop is engaged", Describe());
  world_->SetLamp(on, intensity);
  return Ok();
}

Status SimLightArm::Stop() {
  TOILE_RETURN_IF_ERROR(faults_.Operation("stop"));
  world_->StopArm();
  return Ok();
}

Status SimLightArm::EmergencyStop() {
  // No fault injection: an emergency stop must always get through.
  estopped_ = true;
  world_->StopArm();
  world_->SetLamp(false, world_->lamp_intensity());
  return Ok();
}

Status SimLightArm::ClearEmergencyStop() {
  TOILE_RETURN_IF_ERROR(faults_.Operation("clear emergency stop"));
  estopped_ = false;
  return Ok();
}

// --- registration ---------------------------------------------------------------------------

namespace {

template <typename Device, typename Base>
drivers::DeviceFactory<Base> Factory(const std::shared_ptr<SimWorldPool>& pool) {
  return [pool](const ConfigNode& section) -> Result<std::unique_ptr<Base>> {
    TOILE_ASSIGN_OR_RETURN(SimDeviceOptions options, ReadConfig<SimDeviceOptions>(section));
    const std::filesystem::path rig = section.PathFrom(options.rig);
    auto world = pool->Get(rig);
    if (!world) {
      return std::unexpected(
          world.error().WithContext(fmt::format("{}: {}.rig", section.Where(), section.path())));
    }
    options.rig = rig.string();
    return std::make_unique<Device>(*world, options);
  };
}

// The section and the rig file it names, read and validated; nothing built.
Status CheckSimDevice(const ConfigNode& section) {
  TOILE_ASSIGN_OR_RETURN(SimDeviceOptions options, ReadConfig<SimDeviceOptions>(section));
  if (auto rig = LoadSimRig(section.PathFrom(options.rig)); !rig)
    return std::unexpected(
        rig.error().WithContext(fmt::format("{}: {}.rig", section.Where(), section.path())));
  return Ok();
}

}  // namespace

Status RegisterSimDrivers(drivers::DeviceRegistry& registry,
                          const std::shared_ptr<SimWorldPool>& pool) {
  TOILE_RETURN_IF_ERROR(
      registry.RegisterCamera("sim", "simulated camera rendering the simulated rig",
                              Factory<SimCamera, drivers::Camera>(pool), CheckSimDevice));
  TOILE_RETURN_IF_ERROR(
      registry.RegisterProjector("sim", "simulated projector lighting the simulated rig",
                                 Factory<SimProjector, drivers::Projector>(pool), CheckSimDevice));
  return registry.RegisterLightArm("sim", "simulated light arm over the simulated rig",
                                   Factory<SimLightArm, drivers::LightArm>(pool), CheckSimDevice);
}

}  // namespace toile::sim
