#include "toile/acquisition/steps.h"

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::acquisition {
namespace {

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

}  // namespace

Status CaptureSettingsOptions::Validate() const {
  return Check()
      .InRange("gain_db", gain_db, 0.0, 48.0)
      .Positive("capture_timeout_ms", capture_timeout_ms)
      .InRange("capture_retries", capture_retries, 0, 10)
      .Positive("move_timeout_ms", move_timeout_ms)
      .Done();
}

nlohmann::json PositionJson(const drivers::ArmPosition& position) {
  return {{"azimuth_deg", position.azimuth_deg}, {"elevation_deg", position.elevation_deg}};
}

nlohmann::json PositionsJson(const std::vector<drivers::ArmPosition>& positions) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& p : positions) out.push_back(PositionJson(p));
  return out;
}

ScanSteps::ScanSteps(ScanDevices devices, RecordingWriter& writer,
                     const CaptureSettingsOptions& settings, int total,
                     const std::function<void(const ScanProgress&)>& progress, std::stop_token stop)
    : devices_(devices),
      writer_(writer),
      settings_(settings),
      capture_timeout_(drivers::ToMilliseconds(settings.capture_timeout_ms)),
      move_timeout_(drivers::ToMilliseconds(settings.move_timeout_ms)),
      completed_(writer.completed_steps()),
      progress_(progress),
      stop_(std::move(stop)) {
  state_.total = total;
}

Status ScanSteps::AddStream(std::string_view stream, nlohmann::json configuration, int identify) {
  TOILE_RETURN_IF_ERROR(Finish());
  if (identify & int(Identify::kCamera))
    configuration["camera"] = devices_.camera.Identity().Describe("camera");
  if (identify & int(Identify::kProjector))
    configuration["projector"] = devices_.projector.Identity().Describe("projector");
  if (identify & int(Identify::kArm))
    configuration["arm"] = devices_.arm.Identity().Describe("light arm");
  TOILE_RETURN_IF_ERROR(
      writer_.AddStream(stream, FrameKeys(devices_.camera.Capabilities(), settings_.pixel_format),
                        std::move(configuration)));
  return Ok();
}

Status ScanSteps::Capture(std::string_view stream, const std::string& step, double exposure_us,
                          nlohmann::json data) {
  ++state_.done;
  state_.step_id = step;
  if (completed_.contains(step)) return Ok();
  if (stop_.stop_requested())
    return MakeError(ErrorCode::kCancelled, "scan cancelled before step '{}'", step);
  drivers::CaptureSettings settings{exposure_us, settings_.gain_db, settings_.pixel_format,
                                    drivers::TriggerMode::kSoftware};
  TOILE_ASSIGN_OR_RETURN(drivers::CaptureSettings applied, devices_.camera.Configure(settings));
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
  frame_writer_.Start([this, state = state_, stream = std::string(stream), step,
                       image = std::move(frame.image), data = std::move(data)]() mutable -> Status {
    TOILE_RETURN_IF_ERROR(writer_.WriteFrame(stream, step, image, std::move(data)));
    if (progress_) progress_(state);
    return Ok();
  });
  return Ok();
}

Status ScanSteps::Finish() { return frame_writer_.Wait(); }

// One whole frame of what is shown now: a lost or torn one is captured again, up to
// settings_.capture_retries times, the camera reopened after a loss (a frame of an earlier
// trigger is flushed, never taken for this one).
Status ScanSteps::CaptureWhole(const std::string& step, drivers::Frame& out, int& attempt) {
  drivers::Camera& camera = devices_.camera;
  const int retries = settings_.capture_retries;
  for (attempt = 1;; ++attempt) {
    TOILE_RETURN_IF_ERROR(camera.FlushStale());
    Result<drivers::Frame> frame = camera.Capture(capture_timeout_, stop_);
    const bool lost = !frame && frame.error().code() == ErrorCode::kTimeout;
    if (!lost && !frame) return std::unexpected(frame.error());
    if (!lost && frame->complete) {
      out = std::move(*frame);
      return Ok();
    }
    const std::string what = lost ? frame.error().message()
                                  : fmt::format("frame {} arrived incomplete", frame->sequence);
    if (attempt > retries) {
      return MakeError(lost ? ErrorCode::kTimeout : ErrorCode::kDevice,
                       "step '{}': {} ({} attempts; capture_retries {})", step, what, attempt,
                       retries);
    }
    Logger("acquisition")
        ->warn("step '{}': {}; {}capturing it again ({} of {})", step, what,
               lost ? "reopening the camera and " : "", attempt + 1, retries + 1);
    // A camera that lost a frame may have stopped streaming altogether: reopened, it streams
    // again with its settings.
    if (lost) {
      if (Status back = camera.Reconnect(capture_timeout_, stop_); !back) {
        return std::unexpected(back.error().WithContext(
            fmt::format("step '{}': reopening the camera after a lost frame", step)));
      }
    }
    ++retried_;
  }
}

namespace {

// CapturePatterns' step of pattern i at exposure e.
std::string PatternStep(std::string_view prefix, int i, size_t e) {
  return fmt::format("{}/p{:03d}/e{}", prefix, i, e);
}

}  // namespace

bool ScanSteps::PatternsDone(std::string_view prefix, int patterns,
                             const std::vector<double>& exposures_us) const {
  for (int i = 0; i < patterns; ++i)
    for (size_t e = 0; e < exposures_us.size(); ++e)
      if (!done(PatternStep(prefix, i, e))) return false;
  return true;
}

Status ScanSteps::CapturePatterns(std::string_view stream, std::string_view prefix, int patterns,
                                  const std::vector<double>& exposures_us,
                                  const nlohmann::json& data) {
  for (int i = 0; i < patterns; ++i) {
    bool shown = false;
    for (size_t e = 0; e < exposures_us.size(); ++e) {
      const std::string step = PatternStep(prefix, i, e);
      if (!done(step) && !shown) {
        TOILE_RETURN_IF_ERROR(devices_.projector.Show(i, capture_timeout_, stop_));
        shown = true;
      }
      nlohmann::json d = data.is_object() ? data : nlohmann::json::object();
      d["pattern_index"] = i;
      d["exposure_index"] = e;
      TOILE_RETURN_IF_ERROR(Capture(stream, step, exposures_us[e], std::move(d)));
    }
  }
  return Ok();
}

Status ScanSteps::MoveArm(const drivers::ArmPosition& to, nlohmann::json& data) {
  data["arm"] = PositionJson(to);
  TOILE_RETURN_IF_ERROR(devices_.arm.MoveTo(to, move_timeout_, stop_));
  return RecordArm(data);
}

Status ScanSteps::RecordArm(nlohmann::json& data) {
  TOILE_ASSIGN_OR_RETURN(drivers::ArmStatus status, devices_.arm.GetStatus());
  data["arm_reported"] = PositionJson(status.position);
  return Ok();
}

}  // namespace toile::acquisition
