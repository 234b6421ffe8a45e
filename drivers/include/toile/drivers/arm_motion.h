// How a light arm moves: both axes together along a trapezoidal velocity profile (the longer
// axis sets the time), then a settle time before the arm counts as still. One model serves the
// simulated rig's arm and the Modbus arm simulator (toile-sim-arm).
#pragma once

#include <chrono>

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
};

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
