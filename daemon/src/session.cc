#include "toile/daemon/session.h"

#include <future>

#include "toile/core/log.h"
#include "toile/daemon/reconnecting.h"
#include "toile/drivers/registry.h"
#include "toile/drivers/replay.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/sim/capture.h"
#include "toile/sim/devices.h"
#include "toile/sim/painting.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Result<GeometryPatterns> MakeGeometryPatterns(const sim::ScanOptions& scan, int width, int height) {
  processing::PatternOptions options;
  options.width = width;
  options.height = height;
  options.phase_steps = scan.phase_steps;
  options.phase_period_px = scan.phase_period_px;
  TOILE_ASSIGN_OR_RETURN(processing::PatternDescriptor descriptor,
                         processing::DescribePatterns(options));
  GeometryPatterns out;
  out.sequence.id = fmt::format("gray+phase{}x{}", options.phase_steps, options.phase_period_px);
  for (int i = 0; i < descriptor.size(); ++i)
    out.sequence.patterns.push_back(processing::RenderPattern(descriptor, i));
  out.descriptor = descriptor.ToJson();
  return out;
}

uint64_t EstimateScanBytes(const sim::ScanOptions& scan, int patterns,
                           const drivers::CameraCapabilities& camera, drivers::PixelFormat format) {
  const int channels = drivers::IsBayer(format) || format == drivers::PixelFormat::kYuyv ||
                               format == drivers::PixelFormat::kMjpeg
                           ? 3
                           : 1;
  const uint64_t per_frame = static_cast<uint64_t>(camera.width) * camera.height * channels *
                             (drivers::BitDepth(format) > 8 ? 2 : 1);
  return per_frame * static_cast<uint64_t>(scan.FrameCount(patterns));
}

Status EmergencyStopAll(const sim::ScanDevices& devices) {
  auto arm = std::async(std::launch::async, [&] { return devices.arm.EmergencyStop(); });
  auto projector = std::async(std::launch::async, [&] {
    return devices.projector.ShowSolid(0, std::chrono::milliseconds(1000));
  });
  std::string failed;
  for (auto* done : {&arm, &projector}) {
    if (Status s = done->get(); !s) failed += (failed.empty() ? "" : "; ") + s.error().message();
  }
  if (!failed.empty())
    return MakeError(ErrorCode::kDevice, "emergency stop incomplete: {}", failed);
  Logger("toiled")->warn("emergency stop: arm halted, lamp off, projector black");
  return Ok();
}

namespace {

// A simulated camera's session holds the simulator's truth (truth/: its exact calibration, the
// painting's heightfield and materials, what each pixel sees): processing is calibrated with it
// and the accuracy figures are measured against it.
Status WriteSimulatedTruth(const ConfigNode& camera, sim::SimWorldPool& pool,
                           const fs::path& session) {
  const ConfigNode driver = camera.Child("driver");
  if (!driver.defined() || driver.yaml().as<std::string>("") != "sim") return Ok();
  TOILE_ASSIGN_OR_RETURN(sim::SimDeviceOptions options, ReadConfig<sim::SimDeviceOptions>(camera));
  TOILE_ASSIGN_OR_RETURN(auto world, pool.Get(camera.PathFrom(options.rig)));
  TOILE_RETURN_IF_ERROR(sim::WriteGroundTruth(*world->painting(), session / "truth"));
  return sim::WriteCameraTruth(world->renderer(), session / "truth");
}

}  // namespace

Result<SessionReport> RunSession(const DaemonConfig& config, const SessionOptions& options,
                                 std::stop_token stop,
                                 const std::function<void(const sim::ScanProgress&)>& progress) {
  TOILE_RETURN_IF_ERROR(config.Validate());
  const bool resuming = options.resume;
  if (resuming && !fs::exists(options.directory / kJournalFileName)) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no session to resume (no {}); leave out --resume to start one there",
                     options.directory.string(), kJournalFileName);
  }
  drivers::DeviceRegistry registry;
  auto worlds = std::make_shared<sim::SimWorldPool>();
  TOILE_RETURN_IF_ERROR(sim::RegisterSimDrivers(registry, worlds));
  TOILE_RETURN_IF_ERROR(drivers::RegisterHardwareDrivers(registry));
  TOILE_RETURN_IF_ERROR(
      drivers::RegisterReplayDrivers(registry, std::make_shared<drivers::ReplaySessionPool>()));
  auto recovery = std::make_shared<Recovery>(config.recovery);
  TOILE_ASSIGN_OR_RETURN(auto camera_device, registry.CreateCamera(config.devices.camera));
  TOILE_ASSIGN_OR_RETURN(auto projector_device, registry.CreateProjector(config.devices.projector));
  TOILE_ASSIGN_OR_RETURN(auto arm_device, registry.CreateLightArm(config.devices.arm));
  ReconnectingCamera camera(std::move(camera_device), recovery);
  ReconnectingProjector projector(std::move(projector_device), recovery);
  ReconnectingLightArm arm(std::move(arm_device), recovery);

  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(camera, "camera", stop));
  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(projector, "projector", stop));
  TOILE_RETURN_IF_ERROR(recovery->EnsureHealthy(arm, "light arm", stop));
  const auto caps = projector.Capabilities();
  TOILE_ASSIGN_OR_RETURN(GeometryPatterns patterns,
                         MakeGeometryPatterns(config.scan, caps.width, caps.height));

  if (!resuming) {
    // Refuse to start a scan the disk cannot hold (a resumed one is checked by the writer's
    // full-disk handling: it pauses).
    const uint64_t needed =
        EstimateScanBytes(config.scan, static_cast<int>(patterns.sequence.patterns.size()),
                          camera.Capabilities(), config.scan.pixel_format);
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
    start.plan = config.scan.geometry && config.scan.reflectance ? "geometry+reflectance"
                 : config.scan.geometry                          ? "geometry"
                                                                 : "reflectance";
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
  if (!resuming || !fs::exists(options.directory / "truth"))
    TOILE_RETURN_IF_ERROR(WriteSimulatedTruth(config.devices.camera, *worlds, options.directory));
  Logger("toiled")->info("{} session {}", resuming ? "resuming" : "starting",
                         options.directory.string());

  const sim::ScanDevices devices{camera, projector, arm};
  const Status status = sim::RunScan(config.scan, devices, patterns.sequence, patterns.descriptor,
                                     *writer, progress, stop);
  SessionReport report;
  report.reconnects = recovery->reconnects();
  if (!status && status.error().code() == ErrorCode::kDiskFull) {
    report.exit = ExitStatus::kFail;
    report.stopped = false;
    report.reason = status.error().message();
    report.events = writer->recording().events.size();
    Logger("toiled")->error("{}; the session is paused: free space, then resume it", report.reason);
    return report;
  }
  report.exit = status                                           ? ExitStatus::kSuccess
                : status.error().code() == ErrorCode::kCancelled ? ExitStatus::kAbort
                                                                 : ExitStatus::kFail;
  report.reason = status ? "" : status.error().message();
  TOILE_RETURN_IF_ERROR(writer->Stop(report.exit, report.reason));
  report.events = writer->recording().events.size();
  return report;
}

}  // namespace toile::daemon
