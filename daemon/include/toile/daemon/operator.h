// The person at the rig: the calibration plans need the board moved to its next pose, the chrome
// sphere to its next position, the white target put up. A plan asks its operator and waits.
// On a terminal the operator reads the prompt and presses Enter; on the simulated rig the
// simulator places the targets itself (the rig file's poses and positions).
#pragma once

#include <cstdio>
#include <memory>
#include <stop_token>
#include <string>

#include "toile/acquisition/plan.h"
#include "toile/core/error.h"
#include "toile/sim/world.h"

namespace toile::daemon {

using acquisition::Operator;
using acquisition::Placement;

// Prints the prompt on `out` and waits for a line on the file descriptor `in` (Enter); end of
// input is an error that says the plan needs someone at the rig.
class TerminalOperator : public Operator {
 public:
  TerminalOperator(int in_fd, std::FILE* out) : in_(in_fd), out_(out) {}
  Status Place(const Placement& placement, std::stop_token stop) override;

 private:
  int in_;
  std::FILE* out_;
};

// Places the simulated rig's targets in its world: the board at the rig file's k-th pose
// (targets.board_poses or the default plan), the sphere at its k-th position, the white target.
class SimulatedOperator : public Operator {
 public:
  explicit SimulatedOperator(std::shared_ptr<sim::SimWorld> world) : world_(std::move(world)) {}
  Status Place(const Placement& placement, std::stop_token stop) override;
  const sim::SimWorld& world() const { return *world_; }

 private:
  std::shared_ptr<sim::SimWorld> world_;
};

}  // namespace toile::daemon
