#include <algorithm>
#include <thread>

#include "toile/core/validate.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {

std::string DeviceIdentity::Describe(std::string_view kind) const {
  std::string out = fmt::format("{} {}", driver, kind);
  std::string name = vendor.empty() ? model : (model.empty() ? vendor : vendor + " " + model);
  if (!name.empty()) out += fmt::format(" '{}'", name);
  if (!serial.empty()) out += fmt::format(" (serial {})", serial);
  if (!address.empty()) out += fmt::format(" at {}", address);
  return out;
}

Error CancelledError(std::string_view device, std::string_view operation) {
  return Error(ErrorCode::kCancelled, fmt::format("{}: {} cancelled", device, operation));
}

Error TimeoutError(std::string_view device, std::string_view operation, Milliseconds timeout) {
  return Error(ErrorCode::kTimeout, fmt::format("{}: {} did not complete within {} ms", device,
                                                operation, timeout.count()));
}

void SleepMilliseconds(double ms) {
  if (ms > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(ms));
}

Status RetryWithBackoff(std::string_view device, Milliseconds timeout, const std::stop_token& stop,
                        double initial_ms, double max_ms, const std::function<Status()>& attempt) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  double backoff = initial_ms;
  for (;;) {
    Status status = attempt();
    if (status) return Ok();
    if (stop.stop_requested()) return std::unexpected(CancelledError(device, "reconnect"));
    const auto pause = std::chrono::duration<double, std::milli>(backoff);
    if (std::chrono::steady_clock::now() + pause >= deadline) {
      return MakeError(ErrorCode::kDisconnected, "{}: still absent after {} ms ({})", device,
                       timeout.count(), status.error().message());
    }
    SleepMilliseconds(backoff);
    backoff = std::min(backoff * 2, max_ms);
  }
}

int BitDepth(PixelFormat format) {
  switch (format) {
    case PixelFormat::kMono8:
    case PixelFormat::kBayerRG8:
    case PixelFormat::kYuyv:
    case PixelFormat::kMjpeg:
      return 8;
    case PixelFormat::kMono12:
    case PixelFormat::kBayerRG12:
      return 12;
    case PixelFormat::kMono16:
    case PixelFormat::kBayerRG16:
      return 16;
  }
  return 8;
}

bool IsBayer(PixelFormat format) {
  return format == PixelFormat::kBayerRG8 || format == PixelFormat::kBayerRG12 ||
         format == PixelFormat::kBayerRG16;
}

Status CaptureSettings::Validate() const {
  return Check().Positive("exposure_us", exposure_us).Finite("gain_db", gain_db).Done();
}

Status CameraCapabilities::Supports(const CaptureSettings& s) const {
  TOILE_RETURN_IF_ERROR(s.Validate());
  Check check;
  check.InRange("exposure_us", s.exposure_us, exposure_min_us, exposure_max_us)
      .InRange("gain_db", s.gain_db, gain_min_db, gain_max_db)
      .That(std::find(pixel_formats.begin(), pixel_formats.end(), s.pixel_format) !=
                pixel_formats.end(),
            "pixel_format",
            fmt::format("{} is not offered by this camera", EnumToString(s.pixel_format)))
      .That(std::find(trigger_modes.begin(), trigger_modes.end(), s.trigger) != trigger_modes.end(),
            "trigger", fmt::format("{} is not offered by this camera", EnumToString(s.trigger)));
  return check.Done();
}

Status ValidateSequence(const ProjectorCapabilities& caps, const PatternSequence& sequence) {
  if (sequence.patterns.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "pattern sequence '{}' is empty", sequence.id);
  }
  if (caps.max_patterns > 0 && static_cast<int>(sequence.patterns.size()) > caps.max_patterns) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "pattern sequence '{}' has {} patterns; the projector holds at most {}",
                     sequence.id, sequence.patterns.size(), caps.max_patterns);
  }
  for (size_t i = 0; i < sequence.patterns.size(); ++i) {
    const auto& p = sequence.patterns[i];
    if (p.width() != caps.width || p.height() != caps.height || p.channels() != 1) {
      return MakeError(
          ErrorCode::kInvalidArgument,
          "pattern {} of sequence '{}' is {}x{} with {} channels; the projector needs {}x{} with 1",
          i, sequence.id, p.width(), p.height(), p.channels(), caps.width, caps.height);
    }
  }
  return Ok();
}

Status ArmLimits::Validate() const {
  return Check()
      .InRange("azimuth_min_deg", azimuth_min_deg, -360.0, 360.0)
      .InRange("azimuth_max_deg", azimuth_max_deg, -360.0, 360.0)
      .InRange("elevation_min_deg", elevation_min_deg, -90.0, 90.0)
      .InRange("elevation_max_deg", elevation_max_deg, -90.0, 90.0)
      .That(azimuth_min_deg < azimuth_max_deg, "azimuth_max_deg",
            "must be greater than azimuth_min_deg")
      .That(elevation_min_deg < elevation_max_deg, "elevation_max_deg",
            "must be greater than elevation_min_deg")
      .Done();
}

Status ArmLimits::Contains(const ArmPosition& t) const {
  if (!std::isfinite(t.azimuth_deg) || !std::isfinite(t.elevation_deg)) {
    return MakeError(ErrorCode::kInvalidArgument, "arm target ({}, {}) is not a finite position",
                     t.azimuth_deg, t.elevation_deg);
  }
  if (t.azimuth_deg < azimuth_min_deg || t.azimuth_deg > azimuth_max_deg) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "arm target azimuth {} deg is outside the limits [{}, {}] deg", t.azimuth_deg,
                     azimuth_min_deg, azimuth_max_deg);
  }
  if (t.elevation_deg < elevation_min_deg || t.elevation_deg > elevation_max_deg) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "arm target elevation {} deg is outside the limits [{}, {}] deg",
                     t.elevation_deg, elevation_min_deg, elevation_max_deg);
  }
  return Ok();
}

}  // namespace toile::drivers
