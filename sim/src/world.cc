#include "toile/sim/world.h"

#include <cmath>

#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/sim/random.h"

namespace toile::sim {
namespace {

// Distance covered after `t` seconds of a move of length `d` with a trapezoidal velocity profile.
double Travelled(double t, double d, double v, double a) {
  if (d <= 0) return 0;
  const double t_acc = v / a;
  if (d < v * t_acc) {  // triangular: never reaches full speed
    const double half = std::sqrt(d / a);
    if (t <= half) return 0.5 * a * t * t;
    const double tt = std::min(t, 2 * half) - half;
    return 0.5 * d + a * half * tt - 0.5 * a * tt * tt;
  }
  const double t_cruise = (d - v * t_acc) / v;
  if (t <= t_acc) return 0.5 * a * t * t;
  if (t <= t_acc + t_cruise) return 0.5 * v * t_acc + v * (t - t_acc);
  const double tt = std::min(t - t_acc - t_cruise, t_acc);
  return 0.5 * v * t_acc + v * t_cruise + v * tt - 0.5 * a * tt * tt;
}

double MoveDuration(double d, double v, double a) {
  if (d <= 0) return 0;
  const double t_acc = v / a;
  if (d < v * t_acc) return 2 * std::sqrt(d / a);
  return d / v + t_acc;
}

}  // namespace

Status SimFaults::Validate() const {
  return Check()
      .NonNegative("drop_every_n", drop_every_n)
      .NonNegative("timeout_every_n", timeout_every_n)
      .NonNegative("corrupt_every_n", corrupt_every_n)
      .NonNegative("disconnect_after", disconnect_after)
      .NonNegative("reconnect_after_ms", reconnect_after_ms)
      .Done();
}

SimWorld::SimWorld(std::shared_ptr<const Painting> painting, std::unique_ptr<CaptureRenderer> renderer)
    : painting_(std::move(painting)), renderer_(std::move(renderer)) {
  motion_.from = motion_.to = {0, 90};
  motion_.start = Clock::now() - std::chrono::hours(1);
}

Result<std::shared_ptr<SimWorld>> SimWorld::Create(const SimRigOptions& rig) {
  TOILE_RETURN_IF_ERROR(rig.Validate());
  TOILE_ASSIGN_OR_RETURN(Painting painting, GeneratePainting(rig.painting));
  return Create(rig, std::make_shared<const Painting>(std::move(painting)));
}

Result<std::shared_ptr<SimWorld>> SimWorld::Create(const SimRigOptions& rig, std::shared_ptr<const Painting> painting) {
  TOILE_ASSIGN_OR_RETURN(auto renderer, CaptureRenderer::Create(rig, painting));
  return std::shared_ptr<SimWorld>(new SimWorld(std::move(painting), std::move(renderer)));
}

void SimWorld::SetProjection(std::shared_ptr<const Image<float>> emission) {
  std::lock_guard lock(mutex_);
  projection_ = std::move(emission);
}

SimWorld::ArmState SimWorld::ArmLocked(Clock::time_point now) const {
  const auto& arm = renderer_->rig().arm;
  const double d = std::max(std::abs(motion_.to.azimuth_deg - motion_.from.azimuth_deg),
                            std::abs(motion_.to.elevation_deg - motion_.from.elevation_deg));
  const double t = std::chrono::duration<double>(now - motion_.start).count();
  ArmState state;
  if (t >= motion_.duration_s) {
    state.position = motion_.to;
    state.moving = false;
    state.settled = t >= motion_.duration_s + arm.settle_ms * 1e-3;
    return state;
  }
  const double f = d > 0 ? Travelled(t, d, arm.speed_deg_s, arm.acceleration_deg_s2) / d : 1.0;
  state.position = {motion_.from.azimuth_deg + f * (motion_.to.azimuth_deg - motion_.from.azimuth_deg),
                    motion_.from.elevation_deg + f * (motion_.to.elevation_deg - motion_.from.elevation_deg)};
  state.moving = true;
  state.settled = false;
  return state;
}

void SimWorld::StartMove(const drivers::ArmPosition& target) {
  std::lock_guard lock(mutex_);
  const auto now = Clock::now();
  const ArmState current = ArmLocked(now);
  const auto& arm = renderer_->rig().arm;
  motion_.from = current.position;
  motion_.to = target;
  motion_.start = now;
  const double d = std::max(std::abs(target.azimuth_deg - current.position.azimuth_deg),
                            std::abs(target.elevation_deg - current.position.elevation_deg));
  motion_.duration_s = MoveDuration(d, arm.speed_deg_s, arm.acceleration_deg_s2);
}

void SimWorld::StopArm() {
  std::lock_guard lock(mutex_);
  const auto now = Clock::now();
  const ArmState current = ArmLocked(now);
  motion_.from = motion_.to = current.position;
  motion_.start = now;
  motion_.duration_s = 0;
}

SimWorld::ArmState SimWorld::Arm() const {
  std::lock_guard lock(mutex_);
  return ArmLocked(Clock::now());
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

AnyImage SimWorld::Capture(double exposure_us, double gain_db, const SensorOptions& sensor, RenderStats* stats) {
  std::unique_lock lock(mutex_);
  const SimRigOptions& rig = renderer_->rig();
  Lighting lighting;
  auto projection = projection_;  // kept alive for the render
  lighting.projector = projection.get();
  lighting.lamp_on = lamp_on_;
  lighting.lamp_intensity_w_sr = rig.arm.lamp_intensity_w_sr * lamp_intensity_;
  lighting.lamp_position = rig.arm.LampPosition(ArmLocked(Clock::now()).position);
  lighting.ambient_irradiance = rig.ambient_irradiance;
  const uint64_t index = captures_++;
  const RenderedState state{projection.get(), lighting.lamp_on, lighting.lamp_intensity_w_sr, lighting.lamp_position.xyz,
                            scene_version_};
  if (!radiance_ || rendered_state_ != state) {
    // Rendering holds the lock: the scene (targets) must not change under it. Every render
    // takes the same sample positions: a sensor's pixel integrates the same area in every frame
    // (jitter that moved between the patterns of a scan would be noise no camera has).
    radiance_ = std::make_shared<const Image<float>>(renderer_->RenderRadiance(lighting, HashKey(rig.noise_seed, 0), stats));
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

}  // namespace toile::sim
