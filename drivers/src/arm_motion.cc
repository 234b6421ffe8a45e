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

double ArmMotionProfile::MoveSeconds(const ArmPosition& from, const ArmPosition& to) const {
  const double d = Distance(from, to);
  return d > 0 ? MoveDuration(d, speed_deg_s, acceleration_deg_s2) + settle_ms * 1e-3 : 0.0;
}

std::vector<size_t> TravelOrder(const std::vector<ArmPosition>& positions,
                                const ArmMotionProfile& profile) {
  const size_t n = positions.size();
  std::vector<size_t> order;
  if (n == 0) return order;
  auto cost = [&](size_t a, size_t b) { return profile.MoveSeconds(positions[a], positions[b]); };
  // Nearest neighbour from the first position; ties go to the earlier one listed.
  std::vector<bool> visited(n, false);
  order.push_back(0);
  visited[0] = true;
  while (order.size() < n) {
    size_t best = n;
    for (size_t k = 0; k < n; ++k) {
      if (!visited[k] && (best == n || cost(order.back(), k) < cost(order.back(), best))) best = k;
    }
    visited[best] = true;
    order.push_back(best);
  }
  // 2-opt on the open path, its start fixed: reverse order[i..j] while that shortens it.
  constexpr double kGain = 1e-9;
  for (bool improved = true; improved;) {
    improved = false;
    for (size_t i = 1; i + 1 < n; ++i) {
      for (size_t j = i + 1; j < n; ++j) {
        const double before =
            cost(order[i - 1], order[i]) + (j + 1 < n ? cost(order[j], order[j + 1]) : 0.0);
        const double after =
            cost(order[i - 1], order[j]) + (j + 1 < n ? cost(order[i], order[j + 1]) : 0.0);
        if (after < before - kGain) {
          std::reverse(order.begin() + std::ptrdiff_t(i), order.begin() + std::ptrdiff_t(j) + 1);
          improved = true;
        }
      }
    }
  }
  return order;
}

double TravelSeconds(const std::vector<ArmPosition>& positions, const std::vector<size_t>& order,
                     const ArmMotionProfile& profile) {
  double seconds = 0;
  for (size_t k = 1; k < order.size(); ++k)
    seconds += profile.MoveSeconds(positions[order[k - 1]], positions[order[k]]);
  return seconds;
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
