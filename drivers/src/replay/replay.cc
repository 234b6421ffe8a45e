#include "toile/drivers/replay.h"

#include <cmath>

#include "toile/core/recording.h"
#include "toile/core/validate.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {
namespace {

constexpr double kExposureToleranceUs = 0.5;
constexpr double kArmToleranceDeg = 1e-3;

// The device state an event was recorded in, from what the scans write into it.
struct RecordedState {
  std::optional<int> pattern;
  bool lamp = false;
  std::optional<ArmPosition> arm;
  double exposure_us = 0;
};

RecordedState StateOf(const EventDoc& event) {
  RecordedState s;
  const auto& d = event.data;
  if (d.contains("pattern_index")) s.pattern = d["pattern_index"].get<int>();
  const std::string kind = d.value("kind", "");
  s.lamp = kind == "lamp" || kind == "highlight";
  if (d.contains("arm"))
    s.arm = ArmPosition{d["arm"].value("azimuth_deg", 0.0), d["arm"].value("elevation_deg", 0.0)};
  s.exposure_us = d.value("exposure_us", 0.0);
  return s;
}

struct ReplayOptions {
  std::string driver;
  std::string session;

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v.Required("session", session);
  }
  Status Validate() const { return Check().NotEmpty("session", session).Done(); }
};

class ReplayDevice {
 public:
  explicit ReplayDevice(std::shared_ptr<ReplaySession> session) : session_(std::move(session)) {}
  DeviceIdentity Id(std::string_view kind) const {
    return {"replay", "Toile", fmt::format("replayed {}", kind), session_->recording().start.uid,
            session_->recording().directory.string()};
  }

 protected:
  std::shared_ptr<ReplaySession> session_;
};

class ReplayCamera final : public Camera, ReplayDevice {
 public:
  using ReplayDevice::ReplayDevice;
  DeviceIdentity Identity() const override { return Id("camera"); }
  Status CheckHealth() override { return Ok(); }
  Status Reconnect(Milliseconds, std::stop_token) override { return Ok(); }
  CameraCapabilities Capabilities() const override {
    return {session_->camera_width(),
            session_->camera_height(),
            {session_->pixel_format()},
            1,
            1e9,
            -100,
            100,
            {TriggerMode::kSoftware, TriggerMode::kFreeRun}};
  }
  Result<CaptureSettings> Configure(const CaptureSettings& wanted) override {
    if (Status ok = Capabilities().Supports(wanted); !ok)
      return std::unexpected(ok.error().WithContext(Identity().Describe("camera")));
    std::lock_guard lock(mutex_);
    settings_ = wanted;
    return settings_;
  }
  CaptureSettings Settings() const override {
    std::lock_guard lock(mutex_);
    return settings_;
  }
  Result<Frame> Capture(Milliseconds, std::stop_token stop) override {
    if (stop.stop_requested())
      return std::unexpected(CancelledError(Identity().Describe("camera"), "capture"));
    TOILE_ASSIGN_OR_RETURN(Frame frame, session_->Capture(Settings().exposure_us));
    frame.settings = Settings();
    return frame;
  }
  Result<int> FlushStale() override { return 0; }

 private:
  mutable std::mutex mutex_;
  CaptureSettings settings_;
};

class ReplayProjector final : public Projector, ReplayDevice {
 public:
  using ReplayDevice::ReplayDevice;
  DeviceIdentity Identity() const override { return Id("projector"); }
  Status CheckHealth() override { return Ok(); }
  Status Reconnect(Milliseconds, std::stop_token) override { return Ok(); }
  ProjectorCapabilities Capabilities() const override {
    return {session_->projector_width(),
            session_->projector_height(),
            0,
            {TriggerMode::kSoftware, TriggerMode::kFreeRun}};
  }
  Status Prepare(const PatternSequence& sequence, Milliseconds) override {
    TOILE_RETURN_IF_ERROR(ValidateSequence(Capabilities(), sequence));
    std::lock_guard lock(mutex_);
    size_ = static_cast<int>(sequence.patterns.size());
    return Ok();
  }
  Status Show(int index, Milliseconds, std::stop_token) override {
    {
      std::lock_guard lock(mutex_);
      if (index < 0 || index >= size_) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "replay projector: pattern {} is not prepared", index);
      }
      showing_ = index;
    }
    session_->Show(index);
    return Ok();
  }
  Status ShowSolid(uint8_t, Milliseconds) override {
    {
      std::lock_guard lock(mutex_);
      showing_.reset();
    }
    session_->Show(std::nullopt);
    return Ok();
  }
  Status SetTriggerOutput(TriggerMode) override { return Ok(); }
  std::optional<int> Showing() const override {
    std::lock_guard lock(mutex_);
    return showing_;
  }

 private:
  mutable std::mutex mutex_;
  int size_ = 0;
  std::optional<int> showing_;
};

class ReplayLightArm final : public LightArm, ReplayDevice {
 public:
  using ReplayDevice::ReplayDevice;
  DeviceIdentity Identity() const override { return Id("light arm"); }
  Status CheckHealth() override { return Ok(); }
  Status Reconnect(Milliseconds, std::stop_token) override { return Ok(); }
  ArmLimits Limits() const override { return {-360, 360, -90, 90}; }
  Status Home(Milliseconds, std::stop_token) override {
    session_->MoveArm({0, 90});
    return Ok();
  }
  Status MoveTo(const ArmPosition& target, Milliseconds, std::stop_token) override {
    TOILE_RETURN_IF_ERROR(Limits().Contains(target));
    session_->MoveArm(target);
    return Ok();
  }
  Result<ArmStatus> GetStatus() override {
    ArmStatus status;
    status.position = session_->arm();
    status.homed = true;
    std::lock_guard lock(mutex_);
    status.lamp_on = lamp_;
    status.lamp_intensity = intensity_;
    return status;
  }
  Status SetLamp(bool on, double intensity) override {
    {
      std::lock_guard lock(mutex_);
      lamp_ = on;
      intensity_ = intensity;
    }
    session_->SetLamp(on);
    return Ok();
  }
  Status Stop() override { return Ok(); }
  Status EmergencyStop() override { return SetLamp(false, intensity_); }
  Status ClearEmergencyStop() override { return Ok(); }

 private:
  std::mutex mutex_;
  bool lamp_ = false;
  double intensity_ = 1;
};

}  // namespace

Result<std::shared_ptr<ReplaySession>> ReplaySession::Open(const std::filesystem::path& directory) {
  TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(directory));
  if (recording.events.empty()) {
    return MakeError(ErrorCode::kNotFound, "replay session {}: no recorded frames",
                     directory.string());
  }
  std::shared_ptr<ReplaySession> session(new ReplaySession(std::move(recording)));
  const Recording& r = session->recording_;
  // The projector's size from the patterns a stream showed: the geometry's, or a calibration's.
  for (const DescriptorDoc& stream : r.descriptors) {
    const auto& options = stream.configuration.value("patterns", nlohmann::json::object())
                              .value("options", nlohmann::json::object());
    if (options.value("width", 0) <= 0) continue;
    session->projector_width_ = options.value("width", 0);
    session->projector_height_ = options.value("height", 0);
    if (stream.name == "geometry") break;
  }
  for (const auto& event : r.events) {
    if (event.frame.empty()) continue;
    TOILE_ASSIGN_OR_RETURN(AnyImage image, r.LoadFrame(event));
    session->camera_width_ = WidthOf(image);
    session->camera_height_ = std::visit([](const auto& i) { return i.height(); }, image);
    if (auto format = EnumFromString<PixelFormat>(event.data.value("pixel_format", "")))
      session->pixel_format_ = *format;
    break;
  }
  return session;
}

void ReplaySession::Show(std::optional<int> pattern) {
  std::lock_guard lock(mutex_);
  pattern_ = pattern;
}

void ReplaySession::SetLamp(bool on) {
  std::lock_guard lock(mutex_);
  lamp_ = on;
}

void ReplaySession::MoveArm(const ArmPosition& position) {
  std::lock_guard lock(mutex_);
  arm_ = position;
}

ArmPosition ReplaySession::arm() const {
  std::lock_guard lock(mutex_);
  return arm_;
}

Result<Frame> ReplaySession::Capture(double exposure_us) {
  std::optional<int> pattern;
  bool lamp;
  ArmPosition arm;
  {
    std::lock_guard lock(mutex_);
    pattern = pattern_;
    lamp = lamp_;
    arm = arm_;
  }
  for (const auto& event : recording_.events) {
    if (event.frame.empty()) continue;
    const RecordedState s = StateOf(event);
    if (s.pattern != pattern || s.lamp != lamp ||
        std::abs(s.exposure_us - exposure_us) > kExposureToleranceUs) {
      continue;
    }
    if (lamp && (!s.arm || std::abs(s.arm->azimuth_deg - arm.azimuth_deg) > kArmToleranceDeg ||
                 std::abs(s.arm->elevation_deg - arm.elevation_deg) > kArmToleranceDeg)) {
      continue;
    }
    Frame frame;
    TOILE_ASSIGN_OR_RETURN(frame.image, recording_.LoadFrame(event));
    frame.bit_depth = event.data.value("bit_depth", 16);
    frame.debayered = event.data.value("debayered", false);
    frame.device_frame_id = event.seq_num;
    std::lock_guard lock(mutex_);
    frame.sequence = ++frames_;
    return frame;
  }
  return MakeError(
      ErrorCode::kNotFound,
      "replay session {} has no frame for {}, lamp {}{}, at {} us: the replayed plan asks for a "
      "capture the recording does not hold",
      recording_.directory.string(), pattern ? fmt::format("pattern {}", *pattern) : "no pattern",
      lamp ? "on" : "off",
      lamp ? fmt::format(" at ({}, {}) deg", arm.azimuth_deg, arm.elevation_deg) : "", exposure_us);
}

Result<std::shared_ptr<ReplaySession>> ReplaySessionPool::Get(
    const std::filesystem::path& directory) {
  std::lock_guard lock(mutex_);
  const auto key = std::filesystem::weakly_canonical(directory);
  if (auto it = sessions_.find(key); it != sessions_.end()) return it->second;
  TOILE_ASSIGN_OR_RETURN(auto session, ReplaySession::Open(directory));
  sessions_[key] = session;
  return session;
}

namespace {

template <typename Device, typename Base>
DeviceFactory<Base> Factory(const std::shared_ptr<ReplaySessionPool>& pool) {
  return [pool](const ConfigNode& section) -> Result<std::unique_ptr<Base>> {
    TOILE_ASSIGN_OR_RETURN(ReplayOptions options, ReadConfig<ReplayOptions>(section));
    const std::filesystem::path directory = section.PathFrom(options.session);
    auto session = pool->Get(directory);
    if (!session) {
      return std::unexpected(session.error().WithContext(
          fmt::format("{}: {}.session", section.Where(), section.path())));
    }
    return std::make_unique<Device>(*session);
  };
}

// The section, and a recording where it points (its journal there).
Status CheckReplay(const ConfigNode& section) {
  TOILE_ASSIGN_OR_RETURN(ReplayOptions options, ReadConfig<ReplayOptions>(section));
  const std::filesystem::path journal = section.PathFrom(options.session) / kJournalFileName;
  if (!std::filesystem::exists(journal))
    return std::unexpected(section.Child("session").MakeError(
        ErrorCode::kNotFound,
        fmt::format("no recording there ('{}' is missing)", journal.string())));
  return Ok();
}

}  // namespace

Status RegisterReplayDrivers(DeviceRegistry& registry,
                             const std::shared_ptr<ReplaySessionPool>& pool) {
  TOILE_RETURN_IF_ERROR(registry.RegisterCamera("replay",
                                                "a recorded session's frames, by device state",
                                                Factory<ReplayCamera, Camera>(pool), CheckReplay));
  TOILE_RETURN_IF_ERROR(registry.RegisterProjector("replay", "a recorded session's projector",
                                                   Factory<ReplayProjector, Projector>(pool),
                                                   CheckReplay));
  return registry.RegisterLightArm("replay", "a recorded session's light arm",
                                   Factory<ReplayLightArm, LightArm>(pool), CheckReplay);
}

}  // namespace toile::drivers
