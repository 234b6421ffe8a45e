// The person at the rig: the calibration plans need the board moved to its next pose, the chrome
// sphere to its next position, the white target put up. A plan asks its operator and waits.
// On a terminal the operator reads the prompt and presses Enter; through the control API a
// client answers it (POST /sessions/{id}/continue); on the simulated rig the simulator places
// the targets itself (the rig file's poses and positions).
#pragma once

#include <condition_variable>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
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

// The person at the rig answering through the control API: Place publishes the prompt (an
// `operator` event, and /status's `operator` while it waits) and waits for Continue of that
// placement, or for the stop. One placement waits at a time: the plan asks them in turn.
class ApiOperator : public Operator {
 public:
  // `publish` gets {"state": "waiting" | "placed" | "cancelled", "kind", "index", "count",
  // "prompt"}; called without the operator's lock held.
  explicit ApiOperator(std::function<void(const nlohmann::json&)> publish)
      : publish_(std::move(publish)) {}
  Status Place(const Placement& placement, std::stop_token stop) override;
  // The placement `index` of `kind` is done. kInvalidArgument, naming what waits, when no
  // placement waits or another one does (an answer to a prompt that has gone).
  Status Continue(std::string_view kind, int index);
  // The placement waiting, as the event has it; null when none.
  nlohmann::json Waiting() const;

 private:
  std::function<void(const nlohmann::json&)> publish_;
  mutable std::mutex mutex_;
  std::condition_variable_any placed_;
  std::optional<Placement> waiting_;
  bool done_ = false;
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
