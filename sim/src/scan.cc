#include "toile/sim/scan.h"

#include <future>

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::sim {
namespace {

using drivers::Milliseconds;

Milliseconds Ms(double ms) { return Milliseconds(static_cast<int64_t>(ms)); }

// The frames' data key: what the camera delivers in the scan's pixel format.
nlohmann::json FrameKeys(const drivers::CameraCapabilities& caps, drivers::PixelFormat format) {
  using F = drivers::PixelFormat;
  const int channels = format == F::kMono8 || format == F::kMono12 || format == F::kMono16 ? 1 : 3;
  const char* dtype = drivers::BitDepth(format) <= 8 ? "uint8" : "uint16";
  return {{"frame", {{"dtype", dtype}, {"shape", {caps.height, caps.width, channels}}, {"source", "camera"}, {"units", "DN"}}}};
}

}  // namespace

Status HemisphereRing::Validate() const {
  return Check()
      .InRange("elevation_deg", elevation_deg, 0.0, 90.0)
      .InRange("count", count, 1, 1000)
      .Finite("azimuth_offset_deg", azimuth_offset_deg)
      .Done();
}

Status ScanOptions::Validate() const {
  Check check;
  check.That(geometry || reflectance, "geometry", "a scan needs geometry or reflectance (or both)");
  check.That(!geometry || !geometry_exposures_us.empty(), "geometry_exposures_us", "must list at least one exposure");
  check.That(!reflectance || !reflectance_exposures_us.empty(), "reflectance_exposures_us", "must list at least one exposure");
  for (double e : geometry_exposures_us) check.Positive("geometry_exposures_us", e);
  for (double e : reflectance_exposures_us) check.Positive("reflectance_exposures_us", e);
  check.That(!reflectance || !rings.empty(), "rings", "must list at least one ring of lamp positions");
  for (size_t i = 0; i < rings.size(); ++i) check.Nested(fmt::format("rings[{}]", i), rings[i].Validate());
  return check.InRange("lamp_intensity", lamp_intensity, 0.0, 1.0)
      .Positive("capture_timeout_ms", capture_timeout_ms)
      .Positive("move_timeout_ms", move_timeout_ms)
      .Done();
}

std::vector<drivers::ArmPosition> ScanOptions::LampPositions() const {
  std::vector<drivers::ArmPosition> positions;
  for (const auto& ring : rings) {
    for (int k = 0; k < ring.count; ++k) {
      double az = ring.azimuth_offset_deg + 360.0 * k / ring.count;
      az = std::fmod(az + 180.0, 360.0);
      if (az < 0) az += 360;
      positions.push_back({az - 180.0, ring.elevation_deg});
    }
  }
  return positions;
}

int ScanOptions::FrameCount(int patterns) const {
  int frames = 0;
  if (geometry) frames += patterns * static_cast<int>(geometry_exposures_us.size());
  if (reflectance) frames += static_cast<int>(LampPositions().size() * reflectance_exposures_us.size());
  return frames;
}

Status RunScan(const ScanOptions& options, ScanDevices devices, const drivers::PatternSequence& patterns,
               const nlohmann::json& pattern_descriptor, RecordingWriter& writer,
               const std::function<void(const ScanProgress&)>& progress, std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  auto log = Logger("sim");
  const std::set<std::string> completed = writer.recording().CompletedSteps();
  const drivers::CameraCapabilities caps = devices.camera.Capabilities();
  ScanProgress state{0, options.FrameCount(static_cast<int>(patterns.patterns.size())), ""};
  const Milliseconds capture_timeout = Ms(options.capture_timeout_ms), move_timeout = Ms(options.move_timeout_ms);

  // Frames are written by one background task while the next is captured; at most one write
  // is in flight, so the journal keeps capture order and an error stops the scan at the next frame.
  std::future<Status> pending;
  auto finish_pending = [&]() -> Status {
    if (!pending.valid()) return Ok();
    return pending.get();
  };
  auto capture = [&](std::string_view stream, const std::string& step, double exposure_us, nlohmann::json data) -> Status {
    ++state.done;
    state.step_id = step;
    if (completed.contains(step)) return Ok();  // recorded before an interruption
    if (stop.stop_requested()) return MakeError(ErrorCode::kCancelled, "scan cancelled before step '{}'", step);
    drivers::CaptureSettings settings{exposure_us, options.gain_db, options.pixel_format, drivers::TriggerMode::kSoftware};
    TOILE_ASSIGN_OR_RETURN(drivers::CaptureSettings applied, devices.camera.Configure(settings));
    TOILE_RETURN_IF_ERROR(devices.camera.FlushStale());
    TOILE_ASSIGN_OR_RETURN(drivers::Frame frame, devices.camera.Capture(capture_timeout, stop));
    if (!frame.complete) {
      return MakeError(ErrorCode::kDevice, "step '{}': frame {} arrived incomplete", step, frame.sequence);
    }
    data["exposure_us"] = applied.exposure_us;
    data["gain_db"] = applied.gain_db;
    data["pixel_format"] = EnumToString(applied.pixel_format);
    data["bit_depth"] = frame.bit_depth;
    data["camera_sequence"] = frame.sequence;
    data["device_timestamp_ns"] = frame.device_timestamp_ns;
    TOILE_RETURN_IF_ERROR(finish_pending());
    pending = std::async(std::launch::async, [&writer, &progress, state, stream = std::string(stream), step,
                                              image = std::move(frame.image), data = std::move(data)]() mutable -> Status {
      TOILE_RETURN_IF_ERROR(writer.WriteFrame(stream, step, image, std::move(data)));
      if (progress) progress(state);
      return Ok();
    });
    return Ok();
  };
  // Whatever happens, the frame being written is finished before returning.
  struct Drain {
    std::future<Status>& pending;
    ~Drain() {
      if (pending.valid()) pending.wait();
    }
  } drain{pending};

  if (options.geometry) {
    TOILE_RETURN_IF_ERROR(writer.AddStream(
        "geometry", FrameKeys(caps, options.pixel_format),
        {{"patterns", pattern_descriptor},
         {"exposures_us", options.geometry_exposures_us},
         {"camera", devices.camera.Identity().Describe("camera")},
         {"projector", devices.projector.Identity().Describe("projector")}}));
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
    TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, move_timeout));
    for (int i = 0; i < static_cast<int>(patterns.patterns.size()); ++i) {
      bool shown = false;
      for (size_t e = 0; e < options.geometry_exposures_us.size(); ++e) {
        const std::string step = fmt::format("geometry/p{:03d}/e{}", i, e);
        if (!completed.contains(step) && !shown) {
          TOILE_RETURN_IF_ERROR(devices.projector.Show(i, capture_timeout, stop));
          shown = true;
        }
        TOILE_RETURN_IF_ERROR(capture("geometry", step, options.geometry_exposures_us[e],
                                      {{"pattern_index", i}, {"exposure_index", e}}));
      }
    }
  }
  if (options.reflectance) {
    const auto positions = options.LampPositions();
    TOILE_RETURN_IF_ERROR(finish_pending());  // the writer serves one caller at a time
    TOILE_RETURN_IF_ERROR(writer.AddStream(
        "reflectance", FrameKeys(caps, options.pixel_format),
        {{"exposures_us", options.reflectance_exposures_us},
         {"lamp_positions", positions.size()},
         {"lamp_intensity", options.lamp_intensity},
         {"camera", devices.camera.Identity().Describe("camera")},
         {"arm", devices.arm.Identity().Describe("light arm")}}));
    TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, capture_timeout));
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
    for (size_t k = 0; k < positions.size(); ++k) {
      bool moved = false;
      for (size_t e = 0; e < options.reflectance_exposures_us.size(); ++e) {
        const std::string step = fmt::format("reflectance/l{:03d}/e{}", k, e);
        nlohmann::json data = {{"light_index", k},
                               {"exposure_index", e},
                               {"arm", {{"azimuth_deg", positions[k].azimuth_deg}, {"elevation_deg", positions[k].elevation_deg}}},
                               {"lamp_intensity", options.lamp_intensity}};
        if (!completed.contains(step)) {
          if (!moved) {
            TOILE_RETURN_IF_ERROR(devices.arm.MoveTo(positions[k], move_timeout, stop));
            moved = true;
          }
          TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, devices.arm.GetStatus());
          data["arm_reported"] = {{"azimuth_deg", status.position.azimuth_deg},
                                  {"elevation_deg", status.position.elevation_deg}};
        }
        TOILE_RETURN_IF_ERROR(capture("reflectance", step, options.reflectance_exposures_us[e], std::move(data)));
      }
    }
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  }
  TOILE_RETURN_IF_ERROR(finish_pending());
  log->info("scan into '{}' complete: {} frames", writer.directory().string(), writer.recording().events.size());
  return Ok();
}

}  // namespace toile::sim
