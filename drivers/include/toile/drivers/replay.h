// Replay devices: a recorded session served back by device state, so that the same
// orchestration and processing run on a recording (re-process with a newer version, test without
// hardware). Registered as "replay"; the three devices of one session share its state:
//
//   camera: {driver: replay, session: sessions/one}
//   projector: {driver: replay, session: sessions/one}
//   arm: {driver: replay, session: sessions/one}
//
// The camera returns the recorded frame taken in the state the projector and the arm are in now:
// the pattern shown (or a solid level), the lamp on or off and the arm's position, at the
// exposure it is configured for. A state the session never recorded is kNotFound, named.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>

#include "toile/core/recording.h"
#include "toile/drivers/registry.h"

namespace toile::drivers {

class ReplaySession {
 public:
  static Result<std::shared_ptr<ReplaySession>> Open(const std::filesystem::path& directory);

  // Device state, set by the replay projector and arm.
  void Show(std::optional<int> pattern);
  void SetLamp(bool on);
  void MoveArm(const ArmPosition& position);

  // The recorded frame for the current state at `exposure_us`.
  Result<Frame> Capture(double exposure_us);
  const Recording& recording() const { return recording_; }
  int projector_width() const { return projector_width_; }
  int projector_height() const { return projector_height_; }
  int camera_width() const { return camera_width_; }
  int camera_height() const { return camera_height_; }
  PixelFormat pixel_format() const { return pixel_format_; }
  ArmPosition arm() const;

 private:
  explicit ReplaySession(Recording recording) : recording_(std::move(recording)) {}
  Recording recording_;
  int projector_width_ = 0, projector_height_ = 0, camera_width_ = 0, camera_height_ = 0;
  PixelFormat pixel_format_ = PixelFormat::kMono16;
  mutable std::mutex mutex_;
  std::optional<int> pattern_;
  bool lamp_ = false;
  ArmPosition arm_{0, 90};
  uint64_t frames_ = 0;
};

// Opens each session once; the devices of one session share it.
class ReplaySessionPool {
 public:
  Result<std::shared_ptr<ReplaySession>> Get(const std::filesystem::path& directory);

 private:
  std::mutex mutex_;
  std::map<std::filesystem::path, std::shared_ptr<ReplaySession>> sessions_;
};

Status RegisterReplayDrivers(DeviceRegistry& registry,
                             const std::shared_ptr<ReplaySessionPool>& pool);

}  // namespace toile::drivers
