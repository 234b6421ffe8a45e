// The one simulated world the simulated devices share: what the projector shows, where the arm
// is (it takes time to move and settle), whether the lamp is on, which targets stand in the
// scene. The camera renders this state at the moment it captures.
#pragma once

#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include "toile/drivers/arm_motion.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/sim/capture.h"

namespace toile::sim {

using Clock = std::chrono::steady_clock;

class SimWorld {
 public:
  static Result<std::shared_ptr<SimWorld>> Create(const SimRigOptions& rig);
  static Result<std::shared_ptr<SimWorld>> Create(const SimRigOptions& rig,
                                                  std::shared_ptr<const Painting> painting);

  const SimRigOptions& rig() const { return renderer_->rig(); }
  const CaptureRenderer& renderer() const { return *renderer_; }
  std::shared_ptr<const Painting> painting() const { return painting_; }

  // Projector: emitted light (nullptr: dark).
  void SetProjection(std::shared_ptr<const Image<float>> emission);

  // Arm: starts a move to `target` (already limit-checked) from wherever the arm is now.
  void StartMove(const drivers::ArmPosition& target);
  void StopArm();
  using ArmState = drivers::ArmMotion::State;
  ArmState Arm() const;
  void SetLamp(bool on, double intensity);
  bool lamp_on() const;
  double lamp_intensity() const;

  Status SetTargets(const TargetState& targets);

  // Renders what the camera sees now and exposes it. Each call advances the noise sequence,
  // so the n-th capture of a world made from the same options is identical byte for byte.
  // The scene's radiance depends only on the lighting and the targets, so consecutive captures
  // of an unchanged scene (an exposure bracket) render once and expose the same radiance again;
  // and while the lamp is off the scene's light transport from the projector is traced once per
  // placement of the targets, each pattern then a sum over it (ProjectorTransport).
  AnyImage Capture(double exposure_us, double gain_db, const SensorOptions& sensor,
                   RenderStats* stats = nullptr);
  uint64_t captures() const;
  uint64_t renders() const;

 private:
  SimWorld(std::shared_ptr<const Painting> painting, std::unique_ptr<CaptureRenderer> renderer);

  std::shared_ptr<const Painting> painting_;
  std::unique_ptr<CaptureRenderer> renderer_;
  mutable std::mutex mutex_;
  std::shared_ptr<const Image<float>> projection_;
  drivers::ArmMotion motion_;
  bool lamp_on_ = false;
  double lamp_intensity_ = 1.0;
  uint64_t captures_ = 0;
  uint64_t renders_ = 0;
  uint64_t scene_version_ = 0;  // bumped by every change of the targets
  // The last render and the state it was made in.
  struct RenderedState {
    const Image<float>* projection = nullptr;
    bool lamp_on = false;
    double lamp_intensity = 0;
    Eigen::Vector3d lamp_position;
    uint64_t scene_version = 0;
    bool operator==(const RenderedState&) const = default;
  };
  std::optional<RenderedState> rendered_state_;
  std::shared_ptr<const Image<float>> rendered_projection_;  // keeps the pointer above meaningful
  std::shared_ptr<const Image<float>> radiance_;
  // The projector's transport through the scene of `transport_version_` (lamp-less captures).
  std::unique_ptr<const ProjectorTransport> transport_;
  uint64_t transport_version_ = 0;
};

// Faults the simulated devices inject, for the reliability work. Counts are of operations on
// that device; 0 disables a fault.
struct SimFaults {
  int drop_every_n = 0;              // every n-th capture is lost (the call times out)
  int timeout_every_n = 0;           // every n-th blocking call waits out its timeout
  int corrupt_every_n = 0;           // every n-th frame arrives torn (Frame::complete = false)
  int disconnect_after = 0;          // after this many operations the device vanishes...
  double reconnect_after_ms = 2000;  // ...and can be reopened this long after

  template <typename V>
  void Fields(V& v) {
    v("drop_every_n", drop_every_n);
    v("timeout_every_n", timeout_every_n);
    v("corrupt_every_n", corrupt_every_n);
    v("disconnect_after", disconnect_after);
    v("reconnect_after_ms", reconnect_after_ms);
  }
  Status Validate() const;
};

// A session's truth/ (docs/simulation.md): the simulator's exact calibration, the painting's
// heightfield and materials, what each pixel sees. The accuracy figures are measured against it,
// and processing can be calibrated with it.
Status WriteSessionTruth(const SimWorld& world, const std::filesystem::path& session);

// Worlds shared by every simulated device opened from the same rig file.
class SimWorldPool {
 public:
  Result<std::shared_ptr<SimWorld>> Get(const std::filesystem::path& rig_file);
  // A world made elsewhere (tests, `toile sim scan`), served for `rig_file`.
  void Put(const std::filesystem::path& rig_file, std::shared_ptr<SimWorld> world);

 private:
  std::mutex mutex_;
  std::map<std::filesystem::path, std::weak_ptr<SimWorld>> worlds_;
  std::map<std::filesystem::path, std::shared_ptr<SimWorld>> pinned_;
};

}  // namespace toile::sim
