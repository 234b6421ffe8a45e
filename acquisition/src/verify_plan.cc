// The verification plan (VDI/VDE 2634 Part 2): the probing sphere, the ball bar and the optical
// flat, each in its positions under every structured-light pattern.
#include <array>
#include <span>

#include "toile/acquisition/plan.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::acquisition {
namespace {

struct Artefact {
  std::string_view name;  // in the steps and the events
  Placement::Kind kind;
  std::string_view spoken;
  // Where each position puts it in the measuring volume (x right and y up in the camera's
  // image, z towards the camera), as the simulator's default positions do; the ones beyond
  // anywhere else in the volume.
  std::span<const std::string_view> where;
};

constexpr std::string_view kSphereWhere[] = {
    "at the centre of the measuring volume", "low, towards its -x -y corner",
    "high, towards its +x -y corner",        "low, towards its +x +y corner",
    "high, towards its -x +y corner",
};
constexpr std::string_view kBallBarWhere[] = {
    "along the space diagonal rising towards +x +y",
    "along the space diagonal rising towards -x +y",
    "along the space diagonal rising towards +x -y",
    "along the space diagonal rising towards -x -y",
    "level along x, across the middle",
    "level along y, across the middle",
    "level along the diagonal of the middle plane",
};
constexpr std::string_view kFlatWhere[] = {
    "level, low in the measuring volume",
    "level, high in the measuring volume",
    "in the middle, tilted 20 degrees about x",
    "in the middle, tilted 20 degrees about x the other way",
    "in the middle, tilted 20 degrees about y",
    "in the middle, tilted 20 degrees about y the other way",
};

constexpr std::array<Artefact, 3> kArtefacts{{
    {"sphere", Placement::Kind::kProbeSphere, "the probing sphere", kSphereWhere},
    {"ballbar", Placement::Kind::kBallBar, "the ball bar", kBallBarWhere},
    {"flat", Placement::Kind::kFlat, "the optical flat", kFlatWhere},
}};

// What the operator is asked for position k of n.
std::string Prompt(const Artefact& a, int k, int n) {
  const std::string_view where = size_t(k) < a.where.size()
                                     ? a.where[size_t(k)]
                                     : std::string_view("anywhere else in the measuring volume");
  return fmt::format("put {} in position {} of {}: {}, and leave it still", a.spoken, k + 1, n,
                     where);
}

}  // namespace

Status VerifyPlanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.That(!exposures_us.empty(), "exposures_us", "must list at least one exposure");
  for (double e : exposures_us) check.Positive("exposures_us", e);
  return check.InRange("sphere_positions", sphere_positions, 0, 100)
      .InRange("ball_bar_positions", ball_bar_positions, 1, 100)
      .InRange("flat_positions", flat_positions, 0, 100)
      .Nested("artefacts", artefacts.Validate())
      .Nested("tolerances", tolerances.Validate())
      .Done();
}

int VerifyPlanOptions::Positions(std::string_view artefact) const {
  if (artefact == "ballbar") return quick ? 1 : ball_bar_positions;
  if (quick) return 0;
  if (artefact == "sphere") return sphere_positions;
  if (artefact == "flat") return flat_positions;
  return 0;
}

int VerifyPlanOptions::FrameCount(int patterns) const {
  int positions = 0;
  for (const Artefact& a : kArtefacts) positions += Positions(a.name);
  return positions * patterns * static_cast<int>(exposures_us.size());
}

namespace {

class VerifyPlan : public ScanPlan {
 public:
  std::string_view name() const override { return "verify"; }
  std::string_view summary() const override {
    return "the sphere, ball bar and flat of VDI/VDE 2634-2 under the codes (plans.verify:)";
  }
  bool needs_operator() const override { return true; }
  std::string NextStep(const std::string& session) const override {
    return fmt::format(
        "check the rig's accuracy with `toile verify {} --calibration calibration.yaml` (the "
        "report goes into its products/verify/)",
        session);
  }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override {
    return in.plans.verify;
  }
  int FrameCount(const PlanInputs& in, int patterns) const override {
    return in.plans.verify.FrameCount(patterns);
  }
  nlohmann::json Targets(const PlanInputs& in) const override {
    return {{"artefacts", ToJson(in.plans.verify.artefacts)}};
  }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    const VerifyPlanOptions& options = in.plans.verify;
    TOILE_RETURN_IF_ERROR(options.Validate());
    const int count = c.patterns.size();
    ScanSteps steps(c.devices, c.writer, options, options.FrameCount(count), c.progress, c.stop);
    nlohmann::json positions = nlohmann::json::object();
    for (const Artefact& a : kArtefacts) positions[std::string(a.name)] = options.Positions(a.name);
    TOILE_RETURN_IF_ERROR(steps.AddStream("verify",
                                          {{"patterns", c.patterns.descriptor},
                                           {"exposures_us", options.exposures_us},
                                           {"artefacts", ToJson(options.artefacts)},
                                           {"tolerances", ToJson(options.tolerances)},
                                           {"positions", positions}},
                                          Identify::kCamera | Identify::kProjector));
    TOILE_RETURN_IF_ERROR(c.devices.arm.SetLamp(false, 0));
    TOILE_RETURN_IF_ERROR(c.devices.projector.Prepare(c.patterns.sequence, steps.move_timeout()));
    for (const Artefact& a : kArtefacts) {
      const int n = options.Positions(a.name);
      for (int k = 0; k < n; ++k) {
        const std::string prefix = fmt::format("verify/{}{:02d}", a.name, k);
        if (steps.PatternsDone(prefix, count, options.exposures_us)) continue;
        TOILE_RETURN_IF_ERROR(steps.Finish());
        TOILE_RETURN_IF_ERROR(c.person->Place({a.kind, k, n, Prompt(a, k, n)}, c.stop));
        TOILE_RETURN_IF_ERROR(steps.CapturePatterns("verify", prefix, count, options.exposures_us,
                                                    {{"artefact", a.name}, {"position_index", k}}));
      }
    }
    TOILE_RETURN_IF_ERROR(steps.Finish());
    Logger("acquisition")
        ->info("verification scan into '{}' complete", c.writer.directory().string());
    return Ok();
  }
};

}  // namespace

std::unique_ptr<ScanPlan> MakeVerifyPlan() { return std::make_unique<VerifyPlan>(); }

}  // namespace toile::acquisition
