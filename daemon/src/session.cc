#include "toile/daemon/session.h"

#include <future>

#include "toile/core/log.h"
#include "toile/daemon/reconnecting.h"
#include "toile/drivers/registry.h"
#include "toile/drivers/replay.h"
#include "toile/sim/devices.h"

namespace toile::daemon {

namespace fs = std::filesystem;

uint64_t EstimateScanBytes(int frames, const drivers::CameraCapabilities& camera,
                           drivers::PixelFormat format) {
  const int channels = drivers::IsBayer(format) || format == drivers::PixelFormat::kYuyv ||
                               format == drivers::PixelFormat::kMjpeg
                           ? 3
                           : 1;
  const uint64_t per_frame = static_cast<uint64_t>(camera.width) * camera.height * channels *
                             (drivers::BitDepth(format) > 8 ? 2 : 1);
  return per_frame * static_cast<uint64_t>(frames);
}

void PauseGate::Pause() {
  std::lock_guard lock(mutex_);
  paused_ = true;
}

void PauseGate::Resume() {
  {
    std::lock_guard lock(mutex_);
    paused_ = false;
  }
  changed_.notify_all();
}

bool PauseGate::paused() const {
  std::lock_guard lock(mutex_);
  return paused_;
}

void PauseGate::WaitWhilePaused(std::stop_token stop) {
  std::unique_lock lock(mutex_);
  if (!paused_) return;
  Logger("daemon.session")->info("session paused after the frame under way");
  changed_.wait(lock, stop, [&] { return !paused_; });
  if (!paused_) Logger("daemon.session")->info("session resumed");
}

bool EmergencyStopReport::ok() const {
  return std::all_of(devices.begin(), devices.end(), [](const DeviceStop& d) { return d.ok; });
}

nlohmann::json EmergencyStopReport::ToJson() const {
  nlohmann::json out{{"stopped", ok()}, {"scan_aborted", scan_aborted}};
  for (const DeviceStop& d : devices) out["devices"][d.device] = {{"ok", d.ok}, {"did", d.did}};
  return out;
}

std::string EmergencyStopReport::Describe() const {
  std::string out;
  for (const DeviceStop& d : devices)
    out += fmt::format("{}{}: {}", out.empty() ? "" : "; ", d.device, d.did);
  return out;
}

namespace {

DeviceStop StopArm(drivers::LightArm& arm) {
  DeviceStop out{"arm", false, ""};
  const Status halted = arm.EmergencyStop();
  const Status dark = arm.SetLamp(false, 0);
  auto status = arm.GetStatus();
  const std::string where =
      status ? fmt::format(" at ({:.1f}, {:.1f}) deg", status->position.azimuth_deg,
                           status->position.elevation_deg)
             : "";
  const bool lamp_off = dark && (!status || !status->lamp_on);
  out.ok = halted && lamp_off;
  out.did = fmt::format("{}{}, {}",
                        halted ? "halted" : "not halted (" + halted.error().message() + ")", where,
                        lamp_off ? "lamp off"
                        : dark   ? "lamp still on"
                                 : "lamp not turned off (" + dark.error().message() + ")");
  return out;
}

DeviceStop StopProjector(drivers::Projector& projector) {
  const Status black = projector.ShowSolid(0, std::chrono::milliseconds(1000));
  return {"projector", bool(black),
          black ? "black" : "not darkened (" + black.error().message() + ")"};
}

DeviceStop Unreachable(std::string device, const Error& error) {
  return {std::move(device), false, "could not be opened to be stopped (" + error.message() + ")"};
}

void LogStop(const EmergencyStopReport& report) {
  if (report.ok())
    Logger("daemon.session")->warn("emergency stop: {}", report.Describe());
  else
    Logger("daemon.session")->error("emergency stop incomplete: {}", report.Describe());
}

}  // namespace

EmergencyStopReport EmergencyStopAll(const acquisition::ScanDevices& devices) {
  auto arm = std::async(std::launch::async, [&] { return StopArm(devices.arm); });
  auto projector = std::async(std::launch::async, [&] { return StopProjector(devices.projector); });
  EmergencyStopReport report;
  report.devices = {arm.get(), projector.get()};
  LogStop(report);
  return report;
}

namespace {

// Every driver: simulated (on the worlds of `worlds`), hardware, replay.
Status RegisterEveryDriver(drivers::DeviceRegistry& registry,
                           const std::shared_ptr<sim::SimWorldPool>& worlds) {
  TOILE_RETURN_IF_ERROR(sim::RegisterSimDrivers(registry, worlds));
  TOILE_RETURN_IF_ERROR(drivers::RegisterHardwareDrivers(registry));
  return drivers::RegisterReplayDrivers(registry, std::make_shared<drivers::ReplaySessionPool>());
}

// The simulated rig's world where the camera is simulated (its session holds the simulator's
// truth, and the simulator places the calibration targets); null for other drivers.
Result<std::shared_ptr<sim::SimWorld>> SimulatedWorld(const ConfigNode& camera,
                                                      sim::SimWorldPool& pool) {
  const ConfigNode driver = camera.Child("driver");
  if (!driver.defined() || driver.yaml().as<std::string>("") != "sim")
    return std::shared_ptr<sim::SimWorld>();
  TOILE_ASSIGN_OR_RETURN(sim::SimDeviceOptions options, ReadConfig<sim::SimDeviceOptions>(camera));
  return pool.Get(camera.PathFrom(options.rig));
}

// The plan's targets must be the simulated rig's: the simulator cannot print another board.
Status CheckSimulatedTargets(const sim::SimRigOptions& rig, const acquisition::ScanPlan& plan,
                             const acquisition::PlanInputs& inputs) {
  const nlohmann::json simulated = {{"board", rig.targets.board.Describe()},
                                    {"sphere_radius_mm", rig.targets.sphere_radius_mm},
                                    {"white_target_albedo", rig.targets.white_target_albedo},
                                    {"artefacts", ToJson(rig.targets.artefacts)}};
  const nlohmann::json targets = plan.Targets(inputs);
  for (const auto& [key, wanted] : targets.items()) {
    if (!simulated.contains(key) || simulated[key] != wanted)
      return MakeError(ErrorCode::kInvalidArgument,
                       "plans.{}.{} {} is not the simulated rig's {} {} (targets.{} of its rig "
                       "file)",
                       plan.name(), key, wanted.dump(), key,
                       simulated.value(key, nlohmann::json()).dump(), key);
  }
  return Ok();
}

}  // namespace

Result<std::unique_ptr<RigDevices>> RigDevices::Open(const DaemonConfig& config,
                                                     std::shared_ptr<sim::SimWorldPool> worlds) {
  auto rig = std::make_unique<RigDevices>();
  drivers::DeviceRegistry registry;
  rig->worlds = worlds ? std::move(worlds) : std::make_shared<sim::SimWorldPool>();
  TOILE_RETURN_IF_ERROR(RegisterEveryDriver(registry, rig->worlds));
  rig->recovery = std::make_shared<Recovery>(config.recovery);
  TOILE_ASSIGN_OR_RETURN(auto camera, registry.CreateCamera(config.devices.camera));
  TOILE_ASSIGN_OR_RETURN(auto projector, registry.CreateProjector(config.devices.projector));
  TOILE_ASSIGN_OR_RETURN(auto arm, registry.CreateLightArm(config.devices.arm));
  rig->camera = std::make_unique<ReconnectingCamera>(std::move(camera), rig->recovery);
  rig->projector = std::make_unique<ReconnectingProjector>(std::move(projector), rig->recovery);
  rig->arm = std::make_unique<ReconnectingLightArm>(std::move(arm), rig->recovery);
  TOILE_ASSIGN_OR_RETURN(rig->world, SimulatedWorld(config.devices.camera, *rig->worlds));
  return rig;
}

EmergencyStopReport EmergencyStopConfigured(const DaemonConfig& config) {
  drivers::DeviceRegistry registry;
  EmergencyStopReport report;
  if (Status registered = RegisterEveryDriver(registry, std::make_shared<sim::SimWorldPool>());
      !registered) {
    report.devices = {Unreachable("arm", registered.error()),
                      Unreachable("projector", registered.error())};
    LogStop(report);
    return report;
  }
  auto arm = std::async(std::launch::async, [&] {
    auto device = registry.CreateLightArm(config.devices.arm);
    return device ? StopArm(**device) : Unreachable("arm", device.error());
  });
  auto projector = std::async(std::launch::async, [&] {
    auto device = registry.CreateProjector(config.devices.projector);
    return device ? StopProjector(**device) : Unreachable("projector", device.error());
  });
  report.devices = {arm.get(), projector.get()};
  LogStop(report);
  return report;
}

Result<DeviceDrivers> CheckDevices(const DaemonConfig& config) {
  drivers::DeviceRegistry registry;
  TOILE_RETURN_IF_ERROR(RegisterEveryDriver(registry, std::make_shared<sim::SimWorldPool>()));
  const DeviceSections& d = config.devices;
  DeviceDrivers out;
  TOILE_ASSIGN_OR_RETURN(out.camera, registry.Check(drivers::DeviceKind::kCamera, d.camera));
  TOILE_ASSIGN_OR_RETURN(out.projector,
                         registry.Check(drivers::DeviceKind::kProjector, d.projector));
  TOILE_ASSIGN_OR_RETURN(out.arm, registry.Check(drivers::DeviceKind::kLightArm, d.arm));
  return out;
}

Result<SessionReport> RunSession(
    const DaemonConfig& config, const SessionOptions& options, std::stop_token stop,
    const std::function<void(const acquisition::ScanProgress&)>& progress) {
  TOILE_RETURN_IF_ERROR(config.Validate());
  const bool resuming = options.resume;
  std::string plan_name = options.plan;
  if (resuming) {
    if (!fs::exists(options.directory / kJournalFileName)) {
      return MakeError(ErrorCode::kNotFound,
                       "{}: no session to resume (no {}); leave out --resume to start one there",
                       options.directory.string(), kJournalFileName);
    }
    TOILE_ASSIGN_OR_RETURN(Recording recorded, ReadRecording(options.directory));
    plan_name = recorded.start.plan;
  }
  auto found = acquisition::FindPlan(plan_name);
  if (!found) return std::unexpected(found.error().WithContext(options.directory.string()));
  const acquisition::ScanPlan& plan = **found;
  const acquisition::PlanInputs inputs = config.plan_inputs();
  // A painting is scanned only on a rig verified recently, where that is required; a resumed
  // session goes on (its frames were taken on the rig as it was verified then).
  if (plan.makes_a_copy() && !options.resume) TOILE_RETURN_IF_ERROR(config.verification.Check());
  TOILE_ASSIGN_OR_RETURN(std::unique_ptr<RigDevices> rig, RigDevices::Open(config, options.worlds));
  ReconnectingCamera& camera = *rig->camera;
  ReconnectingProjector& projector = *rig->projector;
  ReconnectingLightArm& arm = *rig->arm;
  Recovery* recovery = rig->recovery.get();
  const std::shared_ptr<sim::SimWorld>& world = rig->world;
  // The caller sees the devices while they are open.
  struct Announce {
    const SessionOptions& options;
    explicit Announce(const SessionOptions& o, RigDevices* d) : options(o) {
      if (options.on_devices) options.on_devices(d);
    }
    ~Announce() {
      if (options.on_devices) options.on_devices(nullptr);
    }
  } announce(options, rig.get());

  // Who moves the calibration targets: the simulator on its own rig, else the operator.
  std::optional<SimulatedOperator> simulated;
  Operator* person = options.person;
  if (plan.needs_operator() && world) {
    TOILE_RETURN_IF_ERROR(CheckSimulatedTargets(world->rig(), plan, inputs));
    person = &simulated.emplace(world);
  }
  // Before the arm is homed or anything is recorded.
  TOILE_RETURN_IF_ERROR(plan.CheckOperator(person));

  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(camera, "camera", stop));
  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(projector, "projector", stop));
  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(arm, "light arm", stop));
  // An arm that has not found its reference since power-on is homed before the plan moves it.
  {
    TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, arm.GetStatus());
    if (!status.homed) {
      Logger("daemon.session")->info("homing the light arm (not homed since power-on)");
      TOILE_RETURN_IF_ERROR(
          arm.Home(drivers::ToMilliseconds(plan.Settings(inputs).move_timeout_ms), stop));
    }
  }
  const auto caps = projector.Capabilities();
  TOILE_ASSIGN_OR_RETURN(acquisition::GeometryPatterns patterns,
                         acquisition::MakeGeometryPatterns(config.scan, caps.width, caps.height));

  if (!resuming) {
    // Refuse to start a scan the disk cannot hold (a resumed one is checked by the writer's
    // full-disk handling: it pauses).
    const uint64_t needed =
        EstimateScanBytes(plan.FrameCount(inputs, patterns.size()), camera.Capabilities(),
                          plan.Settings(inputs).pixel_format);
    const uint64_t margin = static_cast<uint64_t>(config.storage.margin_mb * 1e6);
    fs::path probe = options.directory;
    while (!probe.empty() && !fs::exists(probe)) probe = probe.parent_path();
    std::error_code ec;
    const auto space = fs::space(probe.empty() ? fs::current_path() : probe, ec);
    if (!ec && space.available < needed + margin) {
      return MakeError(ErrorCode::kDiskFull,
                       "{}: the scan needs about {:.0f} MB plus a {:.0f} MB margin, and {:.0f} MB "
                       "are free; free "
                       "space or lower storage.margin_mb",
                       options.directory.string(), needed / 1e6, margin / 1e6,
                       space.available / 1e6);
    }
  }
  Result<RecordingWriter> writer = [&]() -> Result<RecordingWriter> {
    if (resuming) return RecordingWriter::Resume(options.directory);
    StartDoc start;
    start.plan = std::string(plan.name());
    JsonWriter snapshot;
    const_cast<DaemonConfig&>(config).Fields(snapshot);
    start.config = snapshot.Take();
    start.metadata = {{"source", "toiled"},
                      {"config_file", options.config_file.string()},
                      {"camera", camera.Identity().Describe("camera")},
                      {"projector", projector.Identity().Describe("projector")},
                      {"arm", arm.Identity().Describe("light arm")}};
    return RecordingWriter::Create(options.directory, std::move(start));
  }();
  if (!writer) return std::unexpected(writer.error());
  if (world && (!resuming || !fs::exists(options.directory / "truth")))
    TOILE_RETURN_IF_ERROR(sim::WriteSessionTruth(*world, options.directory));
  Logger("daemon.session")
      ->info("{} {} session {}", resuming ? "resuming" : "starting", plan.name(),
             options.directory.string());

  auto on_frame = [&](const acquisition::ScanProgress& p) {
    if (progress) progress(p);
    if (options.pause) options.pause->WaitWhilePaused(stop);
  };
  const Status status =
      plan.Run(inputs, {rig->devices(), patterns, *writer, person, on_frame, stop});
  SessionReport report;
  report.plan = plan.name();
  report.reconnects = recovery->reconnects();
  // The disk refused a write (full, EIO, out of descriptors): nothing recorded is lost, and the
  // session is left without a stop document, to be resumed once the storage is fixed.
  if (!status &&
      (status.error().code() == ErrorCode::kDiskFull || status.error().code() == ErrorCode::kIo)) {
    report.exit = ExitStatus::kFail;
    report.stopped = false;
    report.reason = status.error().message();
    report.events = writer->event_count();
    Logger("daemon.session")
        ->error(
            "{}; the session is paused: free space (or fix the storage), then "
            "resume it",
            report.reason);
    return report;
  }
  report.exit = status                                           ? ExitStatus::kSuccess
                : status.error().code() == ErrorCode::kCancelled ? ExitStatus::kAbort
                                                                 : ExitStatus::kFail;
  report.reason = status ? "" : status.error().message();
  TOILE_RETURN_IF_ERROR(writer->Stop(report.exit, report.reason));
  report.events = writer->event_count();
  return report;
}

}  // namespace toile::daemon
