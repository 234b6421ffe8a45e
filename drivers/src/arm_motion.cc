#include "toile/drivers/arm_motion.h"

#include <algorithm>
#include <cmath>

#include "toile/core/validate.h"

namespace toile::drivers {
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

double Distance(const ArmPosition& a, const ArmPosition& b) {
  return std::max(std::abs(b.azimuth_deg - a.azimuth_deg),
                  std::abs(b.elevation_deg - a.elevation_deg));
}

}  // namespace

Status ArmMotionProfile::Validate() const {
  return Check()
      .Positive("speed_deg_s", speed_deg_s)
      .Positive("acceleration_deg_s2", acceleration_deg_s2)
      .NonNegative("settle_ms", settle_ms)
      .Done();
}

// Starts long settled: an arm that has not moved is still.
ArmMotion::ArmMotion(ArmMotionProfile profile, ArmPosition start)
    : profile_(profile), from_(start), to_(start), start_(Clock::now() - std::chrono::hours(1)) {}

ArmMotion::State ArmMotion::At(Clock::time_point now) const {
  const double t = std::chrono::duration<double>(now - start_).count();
  State state;
  if (t >= duration_s_) {
    state.position = to_;
    state.settled = t >= duration_s_ + profile_.settle_ms * 1e-3;
    return state;
  }
  const double d = Distance(from_, to_);
  const double f =
      d > 0 ? Travelled(t, d, profile_.speed_deg_s, profile_.acceleration_deg_s2) / d : 1.0;
  state.position = {from_.azimuth_deg + f * (to_.azimuth_deg - from_.azimuth_deg),
                    from_.elevation_deg + f * (to_.elevation_deg - from_.elevation_deg)};
  state.moving = true;
  state.settled = false;
  return state;
}

void ArmMotion::Start(const ArmPosition& target, Clock::time_point now) {
  from_ = At(now).position;
  to_ = target;
  start_ = now;
  duration_s_ =
      MoveDuration(Distance(from_, to_), profile_.speed_deg_s, profile_.acceleration_deg_s2);
}

void ArmMotion::Stop(Clock::time_point now) {
  from_ = to_ = At(now).position;
  start_ = now;
  duration_s_ = 0;
}

}  // namespace toile::drivers
