#include "toile/daemon/operator.h"

#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "toile/core/log.h"

namespace toile::daemon {

Status TerminalOperator::Place(const Placement& placement, std::stop_token stop) {
  std::fprintf(out_, "\n>>> %s\n>>> press Enter when done (Ctrl-C stops the scan) ",
               placement.prompt.c_str());
  std::fflush(out_);
  Logger("daemon.operator")->info("waiting for the operator: {}", placement.prompt);
  while (!stop.stop_requested()) {
    pollfd fd{in_, POLLIN, 0};
    const int ready = poll(&fd, 1, 100);
    if (ready < 0 && errno != EINTR)
      return MakeError(ErrorCode::kIo, "cannot read the operator's answer: {}",
                       std::strerror(errno));
    if (ready <= 0) continue;
    char c = 0;
    const ssize_t n = read(in_, &c, 1);
    if (n == 0 || (n < 0 && errno != EINTR && errno != EAGAIN)) {
      return MakeError(ErrorCode::kUnsupported,
                       "the plan needs someone at the rig ({}), and standard input is closed: run "
                       "toiled on a terminal",
                       placement.prompt);
    }
    if (n == 1 && c == '\n') return Ok();
  }
  return MakeError(ErrorCode::kCancelled, "stopped while waiting for the operator");
}

namespace {

nlohmann::json PlacementJson(const Placement& p, std::string_view state) {
  return {{"state", state},
          {"kind", EnumToString(p.kind)},
          {"index", p.index},
          {"count", p.count},
          {"prompt", p.prompt}};
}

}  // namespace

Status ApiOperator::Place(const Placement& placement, std::stop_token stop) {
  Logger("daemon.operator")->info("waiting for the operator (API): {}", placement.prompt);
  {
    std::lock_guard lock(mutex_);
    waiting_ = placement;
    done_ = false;
  }
  publish_(PlacementJson(placement, "waiting"));
  bool placed = false;
  {
    std::unique_lock lock(mutex_);
    placed = placed_.wait(lock, stop, [&] { return done_; });
    waiting_.reset();
  }
  publish_(PlacementJson(placement, placed ? "placed" : "cancelled"));
  if (!placed) return MakeError(ErrorCode::kCancelled, "stopped while waiting for the operator");
  return Ok();
}

Status ApiOperator::Continue(std::string_view kind, int index) {
  {
    std::lock_guard lock(mutex_);
    if (!waiting_)
      return MakeError(ErrorCode::kInvalidArgument, "no placement waits for the operator");
    if (EnumToString(waiting_->kind) != kind || waiting_->index != index)
      return MakeError(ErrorCode::kInvalidArgument, "{} {} waits ({} of {}: {}), not {} {}",
                       EnumToString(waiting_->kind), waiting_->index, waiting_->index + 1,
                       waiting_->count, waiting_->prompt, kind, index);
    if (done_) return Ok();  // answered twice before the plan went on
    done_ = true;
  }
  placed_.notify_all();
  return Ok();
}

nlohmann::json ApiOperator::Waiting() const {
  std::lock_guard lock(mutex_);
  if (!waiting_ || done_) return nullptr;
  return PlacementJson(*waiting_, "waiting");
}

Status SimulatedOperator::Place(const Placement& placement, std::stop_token stop) {
  if (stop.stop_requested()) return MakeError(ErrorCode::kCancelled, "stopped");
  const sim::SimRigOptions& rig = world_->rig();
  // The k-th of the rig file's places for the target.
  auto within = [&](size_t places, std::string_view what, std::string_view key) -> Status {
    if (placement.index < static_cast<int>(places) && placement.count <= static_cast<int>(places))
      return Ok();
    return MakeError(ErrorCode::kInvalidArgument,
                     "the plan asks for {} {}; the simulated rig has {} ({} of its rig file)",
                     placement.count, what, places, key);
  };
  switch (placement.kind) {
    case Placement::Kind::kBoard: {
      const auto poses = rig.BoardPoses();
      TOILE_RETURN_IF_ERROR(within(poses.size(), "board poses", "targets.board_poses"));
      return world_->SetTargets(sim::TargetState::Board(poses[size_t(placement.index)]));
    }
    case Placement::Kind::kSphere: {
      const auto positions = rig.SpherePositions();
      TOILE_RETURN_IF_ERROR(
          within(positions.size(), "sphere positions", "targets.sphere_positions_mm"));
      return world_->SetTargets(sim::TargetState::Sphere(positions[size_t(placement.index)]));
    }
    case Placement::Kind::kWhiteTarget:
      return world_->SetTargets(sim::TargetState::WhiteTarget());
    case Placement::Kind::kProbeSphere: {
      const auto positions = rig.ProbeSpheres();
      TOILE_RETURN_IF_ERROR(within(positions.size(), "probing sphere positions",
                                   "targets.probe_sphere_positions_mm"));
      return world_->SetTargets(sim::TargetState::Spheres(
          {positions[size_t(placement.index)]}, rig.targets.artefacts.sphere_diameter_mm / 2));
    }
    case Placement::Kind::kBallBar: {
      const auto bars = rig.BallBars();
      TOILE_RETURN_IF_ERROR(within(bars.size(), "ball bar positions", "targets.ball_bar_poses"));
      const auto& bar = bars[size_t(placement.index)];
      return world_->SetTargets(sim::TargetState::Spheres(
          {bar[0], bar[1]}, rig.targets.artefacts.ball_bar_sphere_diameter_mm / 2));
    }
    case Placement::Kind::kFlat: {
      const auto flats = rig.Flats();
      TOILE_RETURN_IF_ERROR(within(flats.size(), "flat positions", "targets.flat_poses"));
      return world_->SetTargets(sim::TargetState::Flat(flats[size_t(placement.index)],
                                                       rig.targets.artefacts.flat_size_mm));
    }
  }
  return MakeError(ErrorCode::kInternal, "unknown placement");
}

}  // namespace toile::daemon
