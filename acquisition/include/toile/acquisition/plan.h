// A scan plan: what a session captures, by name. toiled --plan, the API's POST /scans, toile sim
// scan --plan and a recording's start document name a plan the same way, and every one of them
// reads what it needs from the plan here: its frame count (the disk estimate, the progress), its
// capture settings, whether someone must move its targets, its targets, what follows it.
//
// Adding a plan: a file in acquisition/src/ with its options, its steps (toile/acquisition/steps.h)
// and a class derived from ScanPlan, and its line in acquisition/src/registry.cc
// (docs/architecture.md shows one).
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <stop_token>
#include <string>

#include "toile/acquisition/plans.h"
#include "toile/acquisition/steps.h"
#include "toile/core/enum_names.h"

namespace toile::acquisition {

// What a plan asks the person at the rig to do before its next steps.
struct Placement {
  // The calibration's targets, then the verification's artefacts (VerifyArtefacts).
  enum class Kind { kBoard, kSphere, kWhiteTarget, kProbeSphere, kBallBar, kFlat };
  Kind kind = Kind::kBoard;
  int index = 0;       // board pose or sphere or artefact position, 0-based
  int count = 1;       // of how many
  std::string prompt;  // what to do, for a person
};

}  // namespace toile::acquisition

template <>
struct toile::EnumNames<toile::acquisition::Placement::Kind> {
  using K = toile::acquisition::Placement::Kind;
  static constexpr std::pair<K, std::string_view> kValues[] = {{K::kBoard, "board"},
                                                               {K::kSphere, "sphere"},
                                                               {K::kWhiteTarget, "white_target"},
                                                               {K::kProbeSphere, "probe_sphere"},
                                                               {K::kBallBar, "ball_bar"},
                                                               {K::kFlat, "flat"}};
};

namespace toile::acquisition {

// The person at the rig (a terminal or a client of the control API), or the simulator placing
// its own targets.
class Operator {
 public:
  virtual ~Operator() = default;
  // Returns once the target is placed and still; kCancelled when `stop` is requested first.
  virtual Status Place(const Placement& placement, std::stop_token stop) = 0;
};

// The structured-light sequence for a projector of `width` x `height`, and its descriptor (stored
// with the streams that show it).
struct GeometryPatterns {
  drivers::PatternSequence sequence;
  nlohmann::json descriptor;
  int size() const { return static_cast<int>(sequence.patterns.size()); }
};
Result<GeometryPatterns> MakeGeometryPatterns(const ScanOptions& scan, int width, int height);

// The options every plan is read from: the scan: section (the standard plan, and the hemisphere
// of lamp positions the others visit) and the plans: section of toiled's configuration.
struct PlanInputs {
  const ScanOptions& scan;
  const PlanOptions& plans;
};

// What a plan runs on.
struct ScanContext {
  ScanDevices devices;
  const GeometryPatterns& patterns;
  RecordingWriter& writer;
  Operator* person = nullptr;  // moves the targets of a plan that needs_operator()
  std::function<void(const ScanProgress&)> progress = {};
  std::stop_token stop = {};
};

class ScanPlan {
 public:
  virtual ~ScanPlan() = default;
  virtual std::string_view name() const = 0;
  // One line: what the plan captures.
  virtual std::string_view summary() const = 0;
  // Someone moves its targets (an Operator): Run refuses to start without one.
  virtual bool needs_operator() const { return false; }
  // A complete session of this plan is processed into a digital copy (toiled, the API).
  virtual bool makes_a_copy() const { return false; }
  // What to do with a complete session of this plan that is not processed into a copy: the
  // command that uses it ("" when there is none).
  virtual std::string NextStep(const std::string& /*session*/) const { return ""; }
  virtual const CaptureSettingsOptions& Settings(const PlanInputs& in) const = 0;
  virtual int FrameCount(const PlanInputs& in, int patterns) const = 0;
  // The targets the plan expects, with the keys of a simulated rig's targets: section (board,
  // sphere_radius_mm, white_target_albedo); empty when it needs none.
  virtual nlohmann::json Targets(const PlanInputs& /*in*/) const {
    return nlohmann::json::object();
  }
  // Runs the steps not yet in context.writer's recording; refused (CheckOperator) where the plan
  // needs an operator and context.person is none.
  Status Run(const PlanInputs& in, const ScanContext& context) const;
  // Ok, or why the plan cannot run with `person`: it needs someone to move its targets.
  Status CheckOperator(const Operator* person) const;

 private:
  // The plan's steps; context.person is set where needs_operator().
  virtual Status RunSteps(const PlanInputs& in, const ScanContext& context) const = 0;
};

// Every plan, in the order --help lists them.
std::span<const ScanPlan* const> Plans();
// The plan named `name`; the error lists the names.
Result<const ScanPlan*> FindPlan(std::string_view name);
// "standard, geometry, …, radiometry or framing".
std::string PlanChoices();
// One line a plan for --help: "  calibration  the board in each pose ... [operator]\n" (someone
// places its targets).
std::string PlansHelp();

}  // namespace toile::acquisition
