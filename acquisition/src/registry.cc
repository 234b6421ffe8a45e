// The plans, by name.
#include "toile/acquisition/plan.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/patterns.h"

namespace toile::acquisition {

std::unique_ptr<ScanPlan> MakeStandardPlan();
std::unique_ptr<ScanPlan> MakeGeometryPlan();
std::unique_ptr<ScanPlan> MakeReflectancePlan();
std::unique_ptr<ScanPlan> MakeCalibrationPlan();
std::unique_ptr<ScanPlan> MakeArmPlan();
std::unique_ptr<ScanPlan> MakeRadiometryPlan();
std::unique_ptr<ScanPlan> MakeFramingPlan();
std::unique_ptr<ScanPlan> MakeVerifyPlan();

namespace {

struct Registry {
  std::vector<std::unique_ptr<ScanPlan>> owned;
  std::vector<const ScanPlan*> plans;

  Registry() {
    for (auto make : {MakeStandardPlan, MakeGeometryPlan, MakeReflectancePlan, MakeCalibrationPlan,
                      MakeArmPlan, MakeRadiometryPlan, MakeVerifyPlan, MakeFramingPlan}) {
      owned.push_back(make());
      plans.push_back(owned.back().get());
    }
  }
};

// Never destroyed: a scan thread that ends while the process exits still finds its plan.
const Registry& TheRegistry() {
  static const Registry* registry = new Registry();
  return *registry;
}

}  // namespace

Status PlanOptions::Validate() const {
  return Check()
      .Nested("calibration", calibration.Validate())
      .Nested("arm", arm.Validate())
      .Nested("radiometry", radiometry.Validate())
      .Nested("verify", verify.Validate())
      .Done();
}

Status ScanPlan::CheckOperator(const Operator* person) const {
  if (!needs_operator() || person) return Ok();
  return MakeError(ErrorCode::kUnsupported,
                   "the {} plan needs someone at the rig to move its targets: run toiled on a "
                   "terminal",
                   name());
}

Status ScanPlan::Run(const PlanInputs& in, const ScanContext& context) const {
  TOILE_RETURN_IF_ERROR(CheckOperator(context.person));
  return RunSteps(in, context);
}

std::span<const ScanPlan* const> Plans() { return TheRegistry().plans; }

Result<const ScanPlan*> FindPlan(std::string_view name) {
  // The standard plan as earlier recordings name it.
  if (name == "geometry+reflectance") name = "standard";
  for (const ScanPlan* plan : Plans())
    if (plan->name() == name) return plan;
  return MakeError(ErrorCode::kInvalidArgument, "no plan '{}' (plans: {})", name, PlanChoices());
}

std::string PlanChoices() {
  std::string out;
  const auto plans = Plans();
  for (size_t i = 0; i < plans.size(); ++i)
    out += fmt::format("{}{}",
                       i == 0                  ? ""
                       : i + 1 == plans.size() ? " or "
                                               : ", ",
                       plans[i]->name());
  return out;
}

std::string PlansHelp() {
  std::string out;
  for (const ScanPlan* plan : Plans())
    out += fmt::format("  {:<12} {}{}\n", plan->name(), plan->summary(),
                       plan->needs_operator() ? " [operator]" : "");
  return out;
}

Result<GeometryPatterns> MakeGeometryPatterns(const ScanOptions& scan, int width, int height) {
  processing::PatternOptions options;
  options.width = width;
  options.height = height;
  options.phase_steps = scan.phase_steps;
  options.phase_period_px = scan.phase_period_px;
  TOILE_ASSIGN_OR_RETURN(processing::PatternDescriptor descriptor,
                         processing::DescribePatterns(options));
  GeometryPatterns out;
  out.sequence.id = fmt::format("gray+phase{}x{}", options.phase_steps, options.phase_period_px);
  for (int i = 0; i < descriptor.size(); ++i)
    out.sequence.patterns.push_back(processing::RenderPattern(descriptor, i));
  out.descriptor = descriptor.ToJson();
  return out;
}

}  // namespace toile::acquisition
