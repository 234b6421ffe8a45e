// The light arm's calibration plan: the chrome sphere at each position under every lamp position.
#include "toile/acquisition/plan.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/drivers/arm_motion.h"

namespace toile::acquisition {

Status ArmScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  return Check()
      .Positive("silhouette_exposure_us", silhouette_exposure_us)
      .Positive("silhouette_lamp_exposure_us", silhouette_lamp_exposure_us)
      .Positive("highlight_exposure_us", highlight_exposure_us)
      .InRange("silhouette_lamp_intensity", silhouette_lamp_intensity, 0.0, 1.0)
      .InRange("highlight_lamp_intensity", highlight_lamp_intensity, 0.0, 1.0)
      .That(highlight_lamp_intensity > 0, "highlight_lamp_intensity",
            "must be above 0: the highlights need the lamp")
      .Done();
}

Status ArmPlanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(ArmScanOptions::Validate());
  return Check()
      .InRange("sphere_positions", sphere_positions, 1, 100)
      .Positive("sphere_radius_mm", sphere_radius_mm)
      .InRange("lamp_stride", lamp_stride, 1, 1000)
      .Done();
}

std::vector<drivers::ArmPosition> EveryNth(const std::vector<drivers::ArmPosition>& positions,
                                           int stride) {
  std::vector<drivers::ArmPosition> out;
  for (size_t k = 0; k < positions.size(); k += size_t(std::max(stride, 1)))
    out.push_back(positions[k]);
  return out;
}

namespace {

// Every step of sphere position `prefix` recorded before an interruption.
bool SphereDone(const ScanSteps& steps, const std::string& prefix, int silhouettes, size_t lamps) {
  for (int j = 0; j < silhouettes; ++j)
    if (!steps.done(fmt::format("{}/silhouette{}", prefix, j))) return false;
  for (size_t l = 0; l < lamps; ++l)
    if (!steps.done(fmt::format("{}/l{:03d}", prefix, l))) return false;
  return true;
}

// The sphere under the projector's white with the lamp off, then under the lamp from each of
// silhouette_lamp_positions with the projector dark.
Status CaptureSilhouettes(const ArmScanOptions& options, ScanSteps& steps, int k,
                          const std::string& prefix) {
  const ScanDevices devices = steps.devices();
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.silhouette_lamp_intensity));
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(255, steps.capture_timeout()));
  TOILE_RETURN_IF_ERROR(steps.Capture("arm", prefix + "/silhouette0",
                                      options.silhouette_exposure_us,
                                      {{"sphere_index", k}, {"kind", "silhouette"}}));
  TOILE_RETURN_IF_ERROR(steps.Finish());
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, steps.capture_timeout()));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.silhouette_lamp_intensity));
  for (size_t lamp : drivers::TravelOrder(options.silhouette_lamp_positions)) {
    const std::string step = fmt::format("{}/silhouette{}", prefix, lamp + 1);
    nlohmann::json data = {{"sphere_index", k}, {"kind", "silhouette"}};
    if (!steps.done(step))
      TOILE_RETURN_IF_ERROR(steps.MoveArm(options.silhouette_lamp_positions[lamp], data));
    TOILE_RETURN_IF_ERROR(
        steps.Capture("arm", step, options.silhouette_lamp_exposure_us, std::move(data)));
  }
  return steps.Finish();
}

// The highlight of the lamp at every position, in `order`.
Status CaptureHighlights(const ArmScanOptions& options, ScanSteps& steps, int k,
                         const std::string& prefix,
                         const std::vector<drivers::ArmPosition>& positions,
                         const std::vector<size_t>& order) {
  const ScanDevices devices = steps.devices();
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.highlight_lamp_intensity));
  for (size_t l : order) {
    const std::string step = fmt::format("{}/l{:03d}", prefix, l);
    nlohmann::json data = {{"sphere_index", k}, {"kind", "highlight"}, {"light_index", l}};
    if (!steps.done(step))
      TOILE_RETURN_IF_ERROR(steps.MoveArm(positions[l], data));
    else
      data["arm"] = PositionJson(positions[l]);
    TOILE_RETURN_IF_ERROR(
        steps.Capture("arm", step, options.highlight_exposure_us, std::move(data)));
  }
  TOILE_RETURN_IF_ERROR(steps.Finish());
  return devices.arm.SetLamp(false, options.highlight_lamp_intensity);
}

}  // namespace

Status RunArmScan(const ArmScanOptions& options, ScanDevices devices,
                  const std::vector<drivers::ArmPosition>& positions, double sphere_radius_mm,
                  int sphere_positions, const std::function<Status(int)>& place_sphere,
                  RecordingWriter& writer, const std::function<void(const ScanProgress&)>& progress,
                  std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (sphere_positions < 1 || positions.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "an arm scan needs at least one sphere position and one lamp position");
  }
  ScanSteps steps(devices, writer, options,
                  options.FrameCount(sphere_positions, int(positions.size())), progress,
                  std::move(stop));
  TOILE_RETURN_IF_ERROR(steps.AddStream("arm",
                                        {{"sphere_radius_mm", sphere_radius_mm},
                                         {"sphere_positions", sphere_positions},
                                         {"lamp_positions", PositionsJson(positions)},
                                         {"lamp_intensity", options.highlight_lamp_intensity}},
                                        Identify::kCamera | Identify::kProjector | Identify::kArm));
  // The same tour for every sphere position, backwards every other one: no way back round.
  const std::vector<size_t> forwards = drivers::TravelOrder(positions);
  const std::vector<size_t> backwards(forwards.rbegin(), forwards.rend());
  const int silhouettes = 1 + int(options.silhouette_lamp_positions.size());
  for (int k = 0; k < sphere_positions; ++k) {
    const std::string prefix = fmt::format("arm/s{:02d}", k);
    if (SphereDone(steps, prefix, silhouettes, positions.size())) continue;
    TOILE_RETURN_IF_ERROR(steps.Finish());
    TOILE_RETURN_IF_ERROR(place_sphere(k));
    TOILE_RETURN_IF_ERROR(CaptureSilhouettes(options, steps, k, prefix));
    TOILE_RETURN_IF_ERROR(
        CaptureHighlights(options, steps, k, prefix, positions, k % 2 == 0 ? forwards : backwards));
  }
  TOILE_RETURN_IF_ERROR(steps.Finish());
  Logger("acquisition")
      ->info("arm scan into '{}' complete: {} sphere positions x {} lamp positions",
             writer.directory().string(), sphere_positions, positions.size());
  return Ok();
}

namespace {

class ArmPlan : public ScanPlan {
 public:
  std::string_view name() const override { return "arm"; }
  std::string_view summary() const override {
    return "the chrome sphere under every lamp position (plans.arm:)";
  }
  bool needs_operator() const override { return true; }
  std::string NextStep(const std::string& session) const override {
    return fmt::format(
        "add it to the calibration with `toile calibrate arm {} --calibration calibration.yaml "
        "--out calibration.yaml`",
        session);
  }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override {
    return in.plans.arm;
  }
  int FrameCount(const PlanInputs& in, int /*patterns*/) const override {
    return in.plans.arm.FrameCount(in.plans.arm.sphere_positions, int(Lamps(in).size()));
  }
  nlohmann::json Targets(const PlanInputs& in) const override {
    return {{"sphere_radius_mm", in.plans.arm.sphere_radius_mm}};
  }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    const ArmPlanOptions& a = in.plans.arm;
    auto place = [&](int k) {
      return c.person->Place(
          {Placement::Kind::kSphere, k, a.sphere_positions,
           fmt::format("take the painting down; put the chrome sphere on the white target, at "
                       "position {} of {}",
                       k + 1, a.sphere_positions)},
          c.stop);
    };
    return RunArmScan(a, c.devices, Lamps(in), a.sphere_radius_mm, a.sphere_positions, place,
                      c.writer, c.progress, c.stop);
  }

  static std::vector<drivers::ArmPosition> Lamps(const PlanInputs& in) {
    return EveryNth(in.scan.LampPositions(), in.plans.arm.lamp_stride);
  }
};

}  // namespace

std::unique_ptr<ScanPlan> MakeArmPlan() { return std::make_unique<ArmPlan>(); }

}  // namespace toile::acquisition
