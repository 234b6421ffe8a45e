#include "toile/sim/scan.h"

#include <algorithm>
#include <future>

#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/drivers/arm_motion.h"

namespace toile::sim {
namespace {

using drivers::Milliseconds;

// The frames' data key: what the camera delivers in the scan's pixel format.
nlohmann::json FrameKeys(const drivers::CameraCapabilities& caps, drivers::PixelFormat format) {
  using F = drivers::PixelFormat;
  const int channels = format == F::kMono8 || format == F::kMono12 || format == F::kMono16 ? 1 : 3;
  const char* dtype = drivers::BitDepth(format) <= 8 ? "uint8" : "uint16";
  return {{"frame",
           {{"dtype", dtype},
            {"shape", {caps.height, caps.width, channels}},
            {"source", "camera"},
            {"units", "DN"}}}};
}

// What every capture of a scan is taken with.
struct CapturerSettings {
  double gain_db = 0;
  drivers::PixelFormat pixel_format = drivers::PixelFormat::kMono16;
  Milliseconds timeout{20000};
  int retries = 2;
};

// Captures frames and writes them with one background task while the next is captured; at
// most one write is in flight, so the journal keeps capture order and an error stops the scan
// at the next frame. Steps already in the recording are skipped (an interrupted scan resumed).
class Capturer {
 public:
  Capturer(drivers::Camera& camera, RecordingWriter& writer, CapturerSettings settings, int total,
           const std::function<void(const ScanProgress&)>& progress, std::stop_token stop)
      : camera_(camera),
        writer_(writer),
        settings_(settings),
        completed_(writer.recording().CompletedSteps()),
        progress_(progress),
        stop_(std::move(stop)) {
    state_.total = total;
  }
  // Whatever happens, the frame being written is finished before the scan returns.
  ~Capturer() {
    if (pending_.valid()) pending_.wait();
  }

  const std::set<std::string>& completed() const { return completed_; }
  std::stop_token stop() const { return stop_; }

  Status Capture(std::string_view stream, const std::string& step, double exposure_us,
                 nlohmann::json data) {
    ++state_.done;
    state_.step_id = step;
    if (completed_.contains(step)) return Ok();  // recorded before an interruption
    if (stop_.stop_requested())
      return MakeError(ErrorCode::kCancelled, "scan cancelled before step '{}'", step);
    drivers::CaptureSettings settings{exposure_us, settings_.gain_db, settings_.pixel_format,
                                      drivers::TriggerMode::kSoftware};
    TOILE_ASSIGN_OR_RETURN(drivers::CaptureSettings applied, camera_.Configure(settings));
    int attempts = 1;
    drivers::Frame frame;
    TOILE_RETURN_IF_ERROR(CaptureWhole(step, frame, attempts));
    if (attempts > 1) data["capture_attempts"] = attempts;
    data["exposure_us"] = applied.exposure_us;
    data["gain_db"] = applied.gain_db;
    data["pixel_format"] = EnumToString(applied.pixel_format);
    data["bit_depth"] = frame.bit_depth;
    if (frame.debayered) data["debayered"] = true;
    data["camera_sequence"] = frame.sequence;
    data["device_timestamp_ns"] = frame.device_timestamp_ns;
    TOILE_RETURN_IF_ERROR(Finish());
    pending_ = std::async(
        std::launch::async,
        [this, state = state_, stream = std::string(stream), step, image = std::move(frame.image),
         data = std::move(data)]() mutable -> Status {
          TOILE_RETURN_IF_ERROR(writer_.WriteFrame(stream, step, image, std::move(data)));
          if (progress_) progress_(state);
          return Ok();
        });
    return Ok();
  }
  // Frames captured again after a loss or a tear, over the scan.
  int retried() const { return retried_; }
  // Waits for the frame being written; the writer serves one caller at a time.
  Status Finish() {
    if (!pending_.valid()) return Ok();
    return pending_.get();
  }

 private:
  drivers::Camera& camera_;
  RecordingWriter& writer_;
  CapturerSettings settings_;
  std::set<std::string> completed_;
  const std::function<void(const ScanProgress&)>& progress_;
  std::stop_token stop_;
  ScanProgress state_;
  std::future<Status> pending_;
  int retried_ = 0;

  // One whole frame of what is shown now: a lost or torn one is captured again, up to
  // settings_.retries times, the camera reopened after a loss (a frame of an earlier trigger is
  // flushed, never taken for this one).
  Status CaptureWhole(const std::string& step, drivers::Frame& out, int& attempt) {
    for (attempt = 1;; ++attempt) {
      TOILE_RETURN_IF_ERROR(camera_.FlushStale());
      Result<drivers::Frame> frame = camera_.Capture(settings_.timeout, stop_);
      const bool lost = !frame && frame.error().code() == ErrorCode::kTimeout;
      if (!lost && !frame) return std::unexpected(frame.error());
      if (!lost && frame->complete) {
        out = std::move(*frame);
        return Ok();
      }
      const std::string what = lost ? frame.error().message()
                                    : fmt::format("frame {} arrived incomplete", frame->sequence);
      if (attempt > settings_.retries) {
        return MakeError(lost ? ErrorCode::kTimeout : ErrorCode::kDevice,
                         "step '{}': {} ({} attempts; capture_retries {})", step, what, attempt,
                         settings_.retries);
      }
      Logger("scan")->warn("step '{}': {}; {}capturing it again ({} of {})", step, what,
                           lost ? "reopening the camera and " : "", attempt + 1,
                           settings_.retries + 1);
      // A camera that lost a frame may have stopped streaming altogether: reopened, it
      // streams again with its settings.
      if (lost) {
        if (Status back = camera_.Reconnect(settings_.timeout, stop_); !back) {
          return std::unexpected(back.error().WithContext(
              fmt::format("step '{}': reopening the camera after a lost frame", step)));
        }
      }
      ++retried_;
    }
  }
};

// Every pattern of the prepared sequence at every exposure: steps "<prefix>/pNNN/eK", events
// with pattern_index and exposure_index (and `data`). A pattern is shown once for its exposures.
Status CapturePatterns(Capturer& capturer, drivers::Projector& projector, std::string_view stream,
                       std::string_view prefix, const drivers::PatternSequence& patterns,
                       const std::vector<double>& exposures_us, const nlohmann::json& data,
                       Milliseconds timeout) {
  for (int i = 0; i < static_cast<int>(patterns.patterns.size()); ++i) {
    bool shown = false;
    for (size_t e = 0; e < exposures_us.size(); ++e) {
      const std::string step = fmt::format("{}/p{:03d}/e{}", prefix, i, e);
      if (!capturer.completed().contains(step) && !shown) {
        TOILE_RETURN_IF_ERROR(projector.Show(i, timeout, capturer.stop()));
        shown = true;
      }
      nlohmann::json d = data.is_object() ? data : nlohmann::json::object();
      d["pattern_index"] = i;
      d["exposure_index"] = e;
      TOILE_RETURN_IF_ERROR(capturer.Capture(stream, step, exposures_us[e], std::move(d)));
    }
  }
  return Ok();
}

}  // namespace

Status CaptureSettingsOptions::Validate() const {
  return Check()
      .InRange("gain_db", gain_db, 0.0, 48.0)
      .Positive("capture_timeout_ms", capture_timeout_ms)
      .InRange("capture_retries", capture_retries, 0, 10)
      .Positive("move_timeout_ms", move_timeout_ms)
      .Done();
}

Status HemisphereRing::Validate() const {
  return Check()
      .InRange("elevation_deg", elevation_deg, 0.0, 90.0)
      .InRange("count", count, 1, 1000)
      .Finite("azimuth_offset_deg", azimuth_offset_deg)
      .Done();
}

Status ScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.That(geometry || reflectance, "geometry", "a scan needs geometry or reflectance (or both)");
  check.That(!geometry || !geometry_exposures_us.empty(), "geometry_exposures_us",
             "must list at least one exposure");
  check.That(!reflectance || !reflectance_exposures_us.empty(), "reflectance_exposures_us",
             "must list at least one exposure");
  for (double e : geometry_exposures_us) check.Positive("geometry_exposures_us", e);
  for (double e : reflectance_exposures_us) check.Positive("reflectance_exposures_us", e);
  check.That(!reflectance || !rings.empty(), "rings",
             "must list at least one ring of lamp positions");
  for (size_t i = 0; i < rings.size(); ++i)
    check.Nested(fmt::format("rings[{}]", i), rings[i].Validate());
  return check.InRange("lamp_intensity", lamp_intensity, 0.0, 1.0).Done();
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
  if (reflectance)
    frames += static_cast<int>((LampPositions().size() + 1) * reflectance_exposures_us.size());
  return frames;
}

Status RunScan(const ScanOptions& options, ScanDevices devices,
               const drivers::PatternSequence& patterns, const nlohmann::json& pattern_descriptor,
               RecordingWriter& writer, const std::function<void(const ScanProgress&)>& progress,
               std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  auto log = Logger("scan");
  const drivers::CameraCapabilities caps = devices.camera.Capabilities();
  const Milliseconds capture_timeout = drivers::ToMilliseconds(options.capture_timeout_ms),
                     move_timeout = drivers::ToMilliseconds(options.move_timeout_ms);
  Capturer capturer(
      devices.camera, writer,
      {options.gain_db, options.pixel_format, capture_timeout, options.capture_retries},
      options.FrameCount(static_cast<int>(patterns.patterns.size())), progress, stop);

  if (options.geometry) {
    TOILE_RETURN_IF_ERROR(
        writer.AddStream("geometry", FrameKeys(caps, options.pixel_format),
                         {{"patterns", pattern_descriptor},
                          {"exposures_us", options.geometry_exposures_us},
                          {"camera", devices.camera.Identity().Describe("camera")},
                          {"projector", devices.projector.Identity().Describe("projector")}}));
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
    TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, move_timeout));
    TOILE_RETURN_IF_ERROR(CapturePatterns(capturer, devices.projector, "geometry", "geometry",
                                          patterns, options.geometry_exposures_us, {},
                                          capture_timeout));
  }
  if (options.reflectance) {
    const auto positions = options.LampPositions();
    TOILE_RETURN_IF_ERROR(capturer.Finish());  // the writer serves one caller at a time
    TOILE_RETURN_IF_ERROR(
        writer.AddStream("reflectance", FrameKeys(caps, options.pixel_format),
                         {{"exposures_us", options.reflectance_exposures_us},
                          {"lamp_positions", positions.size()},
                          {"lamp_intensity", options.lamp_intensity},
                          {"camera", devices.camera.Identity().Describe("camera")},
                          {"arm", devices.arm.Identity().Describe("light arm")}}));
    TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, capture_timeout));
    // The room's stray light at each exposure, lamp off: the fit subtracts it.
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
    for (size_t e = 0; e < options.reflectance_exposures_us.size(); ++e) {
      TOILE_RETURN_IF_ERROR(capturer.Capture(
          "reflectance", fmt::format("reflectance/ambient/e{}", e),
          options.reflectance_exposures_us[e], {{"kind", "ambient"}, {"exposure_index", e}}));
    }
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
    for (size_t k : drivers::TravelOrder(positions)) {
      bool moved = false;
      for (size_t e = 0; e < options.reflectance_exposures_us.size(); ++e) {
        const std::string step = fmt::format("reflectance/l{:03d}/e{}", k, e);
        nlohmann::json data = {{"kind", "lamp"},
                               {"light_index", k},
                               {"exposure_index", e},
                               {"arm",
                                {{"azimuth_deg", positions[k].azimuth_deg},
                                 {"elevation_deg", positions[k].elevation_deg}}},
                               {"lamp_intensity", options.lamp_intensity}};
        if (!capturer.completed().contains(step)) {
          if (!moved) {
            TOILE_RETURN_IF_ERROR(devices.arm.MoveTo(positions[k], move_timeout, stop));
            moved = true;
          }
          TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, devices.arm.GetStatus());
          data["arm_reported"] = {{"azimuth_deg", status.position.azimuth_deg},
                                  {"elevation_deg", status.position.elevation_deg}};
        }
        TOILE_RETURN_IF_ERROR(capturer.Capture(
            "reflectance", step, options.reflectance_exposures_us[e], std::move(data)));
      }
    }
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  }
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  log->info("scan into '{}' complete: {} frames ({} captured again after a loss or a tear)",
            writer.directory().string(), writer.recording().events.size(), capturer.retried());
  return Ok();
}

Status CalibrationScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.That(!exposures_us.empty(), "exposures_us", "must list at least one exposure");
  for (double e : exposures_us) check.Positive("exposures_us", e);
  return check.Done();
}

Status RunCalibrationScan(const CalibrationScanOptions& options, ScanDevices devices,
                          const drivers::PatternSequence& patterns,
                          const nlohmann::json& pattern_descriptor, const nlohmann::json& board,
                          int poses, const std::function<Status(int)>& place_board,
                          RecordingWriter& writer,
                          const std::function<void(const ScanProgress&)>& progress,
                          std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (poses < 1)
    return MakeError(ErrorCode::kInvalidArgument,
                     "a calibration scan needs at least one board pose");
  const drivers::CameraCapabilities caps = devices.camera.Capabilities();
  const Milliseconds capture_timeout = drivers::ToMilliseconds(options.capture_timeout_ms),
                     move_timeout = drivers::ToMilliseconds(options.move_timeout_ms);
  const int per_pose = static_cast<int>(patterns.patterns.size() * options.exposures_us.size());
  Capturer capturer(
      devices.camera, writer,
      {options.gain_db, options.pixel_format, capture_timeout, options.capture_retries},
      poses * per_pose, progress, stop);
  TOILE_RETURN_IF_ERROR(
      writer.AddStream("calibration", FrameKeys(caps, options.pixel_format),
                       {{"patterns", pattern_descriptor},
                        {"exposures_us", options.exposures_us},
                        {"board", board},
                        {"poses", poses},
                        {"camera", devices.camera.Identity().Describe("camera")},
                        {"projector", devices.projector.Identity().Describe("projector")}}));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, 0));
  TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, move_timeout));
  for (int k = 0; k < poses; ++k) {
    const std::string prefix = fmt::format("calibration/b{:02d}", k);
    bool done = true;  // every step of this pose recorded before an interruption
    for (int i = 0; i < static_cast<int>(patterns.patterns.size()) && done; ++i)
      for (size_t e = 0; e < options.exposures_us.size() && done; ++e)
        done = capturer.completed().contains(fmt::format("{}/p{:03d}/e{}", prefix, i, e));
    if (done) continue;
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(place_board(k));
    TOILE_RETURN_IF_ERROR(CapturePatterns(capturer, devices.projector, "calibration", prefix,
                                          patterns, options.exposures_us, {{"pose_index", k}},
                                          capture_timeout));
  }
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  Logger("scan")->info("calibration scan into '{}' complete: {} poses", writer.directory().string(),
                       poses);
  return Ok();
}

Status ArmScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  return Check()
      .Positive("silhouette_exposure_us", silhouette_exposure_us)
      .Positive("silhouette_lamp_exposure_us", silhouette_lamp_exposure_us)
      .Positive("highlight_exposure_us", highlight_exposure_us)
      .InRange("silhouette_lamp_intensity", silhouette_lamp_intensity, 0.0, 1.0)
      .InRange("highlight_lamp_intensity", highlight_lamp_intensity, 0.0, 1.0)
      .That(highlight_lamp_intensity > 0, "highlight_lamp_intensity",
            "must be above 0: the highlights need the lamp")
      .Done();
}

Status RunArmScan(const ArmScanOptions& options, ScanDevices devices,
                  const std::vector<drivers::ArmPosition>& positions, double sphere_radius_mm,
                  int sphere_positions, const std::function<Status(int)>& place_sphere,
                  RecordingWriter& writer, const std::function<void(const ScanProgress&)>& progress,
                  std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (sphere_positions < 1 || positions.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "an arm scan needs at least one sphere position and one lamp position");
  }
  const drivers::CameraCapabilities caps = devices.camera.Capabilities();
  const Milliseconds capture_timeout = drivers::ToMilliseconds(options.capture_timeout_ms),
                     move_timeout = drivers::ToMilliseconds(options.move_timeout_ms);
  Capturer capturer(
      devices.camera, writer,
      {options.gain_db, options.pixel_format, capture_timeout, options.capture_retries},
      options.FrameCount(sphere_positions, int(positions.size())), progress, stop);
  nlohmann::json plan = nlohmann::json::array();
  for (const auto& p : positions)
    plan.push_back({{"azimuth_deg", p.azimuth_deg}, {"elevation_deg", p.elevation_deg}});
  TOILE_RETURN_IF_ERROR(
      writer.AddStream("arm", FrameKeys(caps, options.pixel_format),
                       {{"sphere_radius_mm", sphere_radius_mm},
                        {"sphere_positions", sphere_positions},
                        {"lamp_positions", plan},
                        {"lamp_intensity", options.highlight_lamp_intensity},
                        {"camera", devices.camera.Identity().Describe("camera")},
                        {"projector", devices.projector.Identity().Describe("projector")},
                        {"arm", devices.arm.Identity().Describe("light arm")}}));
  auto move = [&](const drivers::ArmPosition& to, nlohmann::json& data) -> Status {
    data["arm"] = {{"azimuth_deg", to.azimuth_deg}, {"elevation_deg", to.elevation_deg}};
    TOILE_RETURN_IF_ERROR(devices.arm.MoveTo(to, move_timeout, stop));
    TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, devices.arm.GetStatus());
    data["arm_reported"] = {{"azimuth_deg", status.position.azimuth_deg},
                            {"elevation_deg", status.position.elevation_deg}};
    return Ok();
  };
  // The same tour for every sphere position, backwards every other one: no way back round.
  const std::vector<size_t> forwards = drivers::TravelOrder(positions);
  const std::vector<size_t> backwards(forwards.rbegin(), forwards.rend());
  for (int k = 0; k < sphere_positions; ++k) {
    const std::vector<size_t>& highlight_order = k % 2 == 0 ? forwards : backwards;
    const std::string prefix = fmt::format("arm/s{:02d}", k);
    const auto& completed = capturer.completed();
    const int silhouettes = 1 + int(options.silhouette_lamp_positions.size());
    bool done = true;
    for (int j = 0; j < silhouettes && done; ++j)
      done = completed.contains(fmt::format("{}/silhouette{}", prefix, j));
    for (size_t l = 0; l < positions.size() && done; ++l)
      done = completed.contains(fmt::format("{}/l{:03d}", prefix, l));
    if (done) continue;  // recorded before an interruption
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(place_sphere(k));
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.silhouette_lamp_intensity));
    TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(255, capture_timeout));
    TOILE_RETURN_IF_ERROR(capturer.Capture("arm", prefix + "/silhouette0",
                                           options.silhouette_exposure_us,
                                           {{"sphere_index", k}, {"kind", "silhouette"}}));
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, capture_timeout));
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.silhouette_lamp_intensity));
    for (size_t lamp : drivers::TravelOrder(options.silhouette_lamp_positions)) {
      const std::string step = fmt::format("{}/silhouette{}", prefix, lamp + 1);
      nlohmann::json data = {{"sphere_index", k}, {"kind", "silhouette"}};
      if (!completed.contains(step))
        TOILE_RETURN_IF_ERROR(move(options.silhouette_lamp_positions[lamp], data));
      TOILE_RETURN_IF_ERROR(
          capturer.Capture("arm", step, options.silhouette_lamp_exposure_us, std::move(data)));
    }
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.highlight_lamp_intensity));
    for (size_t l : highlight_order) {
      const std::string step = fmt::format("{}/l{:03d}", prefix, l);
      nlohmann::json data = {{"sphere_index", k}, {"kind", "highlight"}, {"light_index", l}};
      if (!completed.contains(step)) {
        TOILE_RETURN_IF_ERROR(move(positions[l], data));
      } else {
        data["arm"] = {{"azimuth_deg", positions[l].azimuth_deg},
                       {"elevation_deg", positions[l].elevation_deg}};
      }
      TOILE_RETURN_IF_ERROR(
          capturer.Capture("arm", step, options.highlight_exposure_us, std::move(data)));
    }
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.highlight_lamp_intensity));
  }
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  Logger("scan")->info("arm scan into '{}' complete: {} sphere positions x {} lamp positions",
                       writer.directory().string(), sphere_positions, positions.size());
  return Ok();
}

Status RadiometryScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.Positive("pattern_exposure_us", pattern_exposure_us);
  check.That(series_exposures_us.size() >= 3, "series_exposures_us",
             "must list three exposures at least (the response needs a series)");
  for (double e : series_exposures_us) check.Positive("series_exposures_us", e);
  for (double v : settings) check.InRange("settings", v, 1e-3, 1.0);
  return check.Positive("lamp_exposure_us", lamp_exposure_us)
      .InRange("lamp_intensity", lamp_intensity, 0.0, 1.0)
      .That(lamp_intensity > 0, "lamp_intensity", "must be above 0")
      .Done();
}

Status RunRadiometryScan(const RadiometryScanOptions& options, ScanDevices devices,
                         const drivers::PatternSequence& patterns,
                         const nlohmann::json& pattern_descriptor,
                         const std::vector<drivers::ArmPosition>& positions, double target_albedo,
                         const std::function<Status()>& place_target, RecordingWriter& writer,
                         const std::function<void(const ScanProgress&)>& progress,
                         std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (positions.empty())
    return MakeError(ErrorCode::kInvalidArgument, "a radiometry scan needs lamp positions");
  const drivers::CameraCapabilities caps = devices.camera.Capabilities();
  const Milliseconds capture_timeout = drivers::ToMilliseconds(options.capture_timeout_ms),
                     move_timeout = drivers::ToMilliseconds(options.move_timeout_ms);
  Capturer capturer(
      devices.camera, writer,
      {options.gain_db, options.pixel_format, capture_timeout, options.capture_retries},
      options.FrameCount(int(patterns.patterns.size()), int(positions.size())), progress, stop);
  nlohmann::json plan = nlohmann::json::array();
  for (const auto& p : positions)
    plan.push_back({{"azimuth_deg", p.azimuth_deg}, {"elevation_deg", p.elevation_deg}});
  TOILE_RETURN_IF_ERROR(
      writer.AddStream("radiometry", FrameKeys(caps, options.pixel_format),
                       {{"patterns", pattern_descriptor},
                        {"exposures_us", {options.pattern_exposure_us}},
                        {"target_albedo", target_albedo},
                        {"lamp_positions", plan},
                        {"lamp_intensity", options.lamp_intensity},
                        {"camera", devices.camera.Identity().Describe("camera")},
                        {"projector", devices.projector.Identity().Describe("projector")},
                        {"arm", devices.arm.Identity().Describe("light arm")}}));
  const auto& completed = capturer.completed();
  auto move = [&](const drivers::ArmPosition& to, nlohmann::json& data,
                  const std::string& step) -> Status {
    data["arm"] = {{"azimuth_deg", to.azimuth_deg}, {"elevation_deg", to.elevation_deg}};
    data["lamp_intensity"] = options.lamp_intensity;
    if (completed.contains(step)) return Ok();
    TOILE_RETURN_IF_ERROR(devices.arm.MoveTo(to, move_timeout, stop));
    TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, devices.arm.GetStatus());
    data["arm_reported"] = {{"azimuth_deg", status.position.azimuth_deg},
                            {"elevation_deg", status.position.elevation_deg}};
    return Ok();
  };
  TOILE_RETURN_IF_ERROR(place_target());
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, capture_timeout));
  const double shortest =
      *std::min_element(options.series_exposures_us.begin(), options.series_exposures_us.end());
  TOILE_RETURN_IF_ERROR(
      capturer.Capture("radiometry", "radiometry/dark", shortest, {{"kind", "dark"}}));
  TOILE_RETURN_IF_ERROR(capturer.Capture("radiometry", "radiometry/ambient",
                                         options.lamp_exposure_us, {{"kind", "ambient"}}));
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, move_timeout));
  TOILE_RETURN_IF_ERROR(CapturePatterns(capturer, devices.projector, "radiometry", "radiometry",
                                        patterns, {options.pattern_exposure_us},
                                        {{"kind", "pattern"}}, capture_timeout));
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, capture_timeout));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
  for (size_t j = 0; j < options.series_exposures_us.size(); ++j) {
    const std::string step = fmt::format("radiometry/s{}", j);
    nlohmann::json data = {{"kind", "series"}};
    TOILE_RETURN_IF_ERROR(move({0, 90}, data, step));
    TOILE_RETURN_IF_ERROR(
        capturer.Capture("radiometry", step, options.series_exposures_us[j], std::move(data)));
  }
  for (size_t j = 0; j < options.settings.size(); ++j) {
    const std::string step = fmt::format("radiometry/i{}", j);
    const double setting = options.settings[j];
    nlohmann::json data = {{"kind", "setting"}};
    TOILE_RETURN_IF_ERROR(move({0, 90}, data, step));
    data["lamp_intensity"] = setting;
    TOILE_RETURN_IF_ERROR(capturer.Finish());
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, setting));
    TOILE_RETURN_IF_ERROR(capturer.Capture(
        "radiometry", step, options.lamp_exposure_us * options.lamp_intensity / setting,
        std::move(data)));
  }
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
  for (size_t l : drivers::TravelOrder(positions)) {
    const std::string step = fmt::format("radiometry/l{:03d}", l);
    nlohmann::json data = {{"kind", "lamp"}, {"light_index", l}};
    TOILE_RETURN_IF_ERROR(move(positions[l], data, step));
    TOILE_RETURN_IF_ERROR(
        capturer.Capture("radiometry", step, options.lamp_exposure_us, std::move(data)));
  }
  TOILE_RETURN_IF_ERROR(capturer.Finish());
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  Logger("scan")->info("radiometry scan into '{}' complete", writer.directory().string());
  return Ok();
}

}  // namespace toile::sim
