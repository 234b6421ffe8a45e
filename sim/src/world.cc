#include "toile/sim/world.h"

#include <cmath>

#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/sim/random.h"

namespace toile::sim {

Status SimFaults::Validate() const {
  return Check()
      .NonNegative("drop_every_n", drop_every_n)
      .NonNegative("timeout_every_n", timeout_every_n)
      .NonNegative("corrupt_every_n", corrupt_every_n)
      .NonNegative("disconnect_after", disconnect_after)
      .NonNegative("reconnect_after_ms", reconnect_after_ms)
      .Done();
}

SimWorld::SimWorld(std::shared_ptr<const Painting> painting,
                   std::unique_ptr<CaptureRenderer> renderer)
    : painting_(std::move(painting)),
      renderer_(std::move(renderer)),
      motion_(renderer_->rig().arm.Motion(), drivers::ArmPosition{0, 90}) {}

Result<std::shared_ptr<SimWorld>> SimWorld::Create(const SimRigOptions& rig) {
  TOILE_RETURN_IF_ERROR(rig.Validate());
  TOILE_ASSIGN_OR_RETURN(Painting painting, GeneratePainting(rig.painting));
  return Create(rig, std::make_shared<const Painting>(std::move(painting)));
}

Result<std::shared_ptr<SimWorld>> SimWorld::Create(const SimRigOptions& rig,
                                                   std::shared_ptr<const Painting> painting) {
  TOILE_ASSIGN_OR_RETURN(auto renderer, CaptureRenderer::Create(rig, painting));
  return std::shared_ptr<SimWorld>(new SimWorld(std::move(painting), std::move(renderer)));
}

void SimWorld::SetProjection(std::shared_ptr<const Image<float>> emission) {
  std::lock_guard lock(mutex_);
  projection_ = std::move(emission);
}

void SimWorld::StartMove(const drivers::ArmPosition& target) {
  std::lock_guard lock(mutex_);
  motion_.Start(target, Clock::now());
}

void SimWorld::StopArm() {
  std::lock_guard lock(mutex_);
  motion_.Stop(Clock::now());
}

SimWorld::ArmState SimWorld::Arm() const {
  std::lock_guard lock(mutex_);
  return motion_.At(Clock::now());
}

void SimWorld::SetLamp(bool on, double intensity) {
  std::lock_guard lock(mutex_);
  lamp_on_ = on;
  lamp_intensity_ = intensity;
}

bool SimWorld::lamp_on() const {
  std::lock_guard lock(mutex_);
  return lamp_on_;
}

double SimWorld::lamp_intensity() const {
  std::lock_guard lock(mutex_);
  return lamp_intensity_;
}

Status SimWorld::SetTargets(const TargetState& targets) {
  std::lock_guard lock(mutex_);
  ++scene_version_;
  return renderer_->SetTargets(targets);
}

AnyImage SimWorld::Capture(double exposure_us, double gain_db, const SensorOptions& sensor,
                           RenderStats* stats) {
  std::unique_lock lock(mutex_);
  const SimRigOptions& rig = renderer_->rig();
  Lighting lighting;
  auto projection = projection_;  // kept alive for the render
  lighting.projector = projection.get();
  lighting.lamp_on = lamp_on_;
  lighting.lamp_intensity_w_sr = rig.arm.lamp_intensity_w_sr * lamp_intensity_;
  lighting.lamp_position = rig.arm.LampPosition(motion_.At(Clock::now()).position);
  lighting.ambient_irradiance = rig.ambient_irradiance;
  const uint64_t index = captures_++;
  const RenderedState state{projection.get(), lighting.lamp_on, lighting.lamp_intensity_w_sr,
                            lighting.lamp_position.xyz, scene_version_};
  if (!radiance_ || rendered_state_ != state) {
    // Rendering holds the lock: the scene (targets) must not change under it. Every render
    // takes the same sample positions: a sensor's pixel integrates the same area in every frame
    // (jitter that moved between the patterns of a scan would be noise no camera has).
    const uint64_t sample_key = HashKey(rig.noise_seed, 0);
    const bool lamp_lights = lighting.lamp_on && lighting.lamp_intensity_w_sr > 0;
    if (lamp_lights) {
      radiance_ = std::make_shared<const Image<float>>(
          renderer_->RenderRadiance(lighting, sample_key, stats));
    } else {
      // The projector alone: its patterns go through the scene's transport, traced once.
      if (!transport_ || transport_version_ != scene_version_) {
        transport_.reset();
        transport_ = std::make_unique<ProjectorTransport>(
            renderer_->TraceProjectorTransport(lighting.ambient_irradiance, sample_key, stats));
        transport_version_ = scene_version_;
      } else if (stats) {
        *stats = RenderStats{};
      }
      radiance_ =
          std::make_shared<const Image<float>>(RenderThrough(*transport_, lighting.projector));
    }
    ++renders_;
    rendered_state_ = state;
    rendered_projection_ = projection;
  } else if (stats) {
    *stats = RenderStats{};
  }
  std::shared_ptr<const Image<float>> radiance = radiance_;
  lock.unlock();
  return Expose(*radiance, sensor, exposure_us, gain_db, HashKey(rig.noise_seed, 2 * index + 1));
}

uint64_t SimWorld::captures() const {
  std::lock_guard lock(mutex_);
  return captures_;
}

uint64_t SimWorld::renders() const {
  std::lock_guard lock(mutex_);
  return renders_;
}

Result<std::shared_ptr<SimWorld>> SimWorldPool::Get(const std::filesystem::path& rig_file) {
  std::error_code ec;
  std::filesystem::path key = std::filesystem::weakly_canonical(rig_file, ec);
  if (ec) key = rig_file;
  std::lock_guard lock(mutex_);
  if (auto it = worlds_.find(key); it != worlds_.end()) {
    if (auto world = it->second.lock()) return world;
  }
  TOILE_ASSIGN_OR_RETURN(SimRigOptions rig, LoadSimRig(rig_file));
  Logger("sim")->info("building the simulated world from '{}'", rig_file.string());
  TOILE_ASSIGN_OR_RETURN(auto world, SimWorld::Create(rig));
  worlds_[key] = world;
  return world;
}

void SimWorldPool::Put(const std::filesystem::path& rig_file, std::shared_ptr<SimWorld> world) {
  std::error_code ec;
  std::filesystem::path key = std::filesystem::weakly_canonical(rig_file, ec);
  if (ec) key = rig_file;
  std::lock_guard lock(mutex_);
  worlds_[key] = world;
  pinned_[key] = std::move(world);
}

Status WriteSessionTruth(const SimWorld& world, const std::filesystem::path& session) {
  TOILE_RETURN_IF_ERROR(WriteGroundTruth(*world.painting(), session / "truth"));
  return WriteCameraTruth(world.renderer(), session / "truth");
}

}  // namespace toile::sim
