// How a light arm moves: both axes together along a trapezoidal velocity profile (the longer
// axis sets the time), then a settle time before the arm counts as still. One model serves the
// simulated rig's arm and the Modbus arm simulator (toile-sim-arm).
#pragma once

#include <chrono>
#include <cstddef>
#include <vector>

#include "toile/drivers/light_arm.h"

namespace toile::drivers {

struct ArmMotionProfile {
  double speed_deg_s = 90;
  double acceleration_deg_s2 = 360;
  double settle_ms = 150;

  template <typename V>
  void Fields(V& v) {
    v("speed_deg_s", speed_deg_s);
    v("acceleration_deg_s2", acceleration_deg_s2);
    v("settle_ms", settle_ms);
  }
  Status Validate() const;
  // Seconds from the start of a move from `from` to `to` until the arm is still there.
  double MoveSeconds(const ArmPosition& from, const ArmPosition& to) const;
};

// The order in which to visit `positions`, starting at the first, whose moves take the least
// time that nearest neighbour and then 2-opt find. A plan listed ring by ring sends the arm back
// round each ring, or across the hemisphere when it takes every k-th position. The order depends
// on the positions only, so that a resumed scan visits what is left in the order it began.
std::vector<size_t> TravelOrder(const std::vector<ArmPosition>& positions,
                                const ArmMotionProfile& profile = {});
// The seconds that visiting `positions` in `order` spends moving and settling, from the first.
double TravelSeconds(const std::vector<ArmPosition>& positions, const std::vector<size_t>& order,
                     const ArmMotionProfile& profile = {});

class ArmMotion {
 public:
  using Clock = std::chrono::steady_clock;
  struct State {
    ArmPosition position;
    bool moving = false;  // between start and arrival
    bool settled = true;  // arrived and past the settle time
  };

  explicit ArmMotion(ArmMotionProfile profile = {}, ArmPosition start = {});

  // Starts a move to `target` from wherever the arm is at `now`.
  void Start(const ArmPosition& target, Clock::time_point now);
  // Stops where the arm is at `now`; it settles from there.
  void Stop(Clock::time_point now);
  State At(Clock::time_point now) const;
  const ArmMotionProfile& profile() const { return profile_; }

 private:
  ArmMotionProfile profile_;
  ArmPosition from_, to_;
  Clock::time_point start_{};
  double duration_s_ = 0;
};

}  // namespace toile::drivers
