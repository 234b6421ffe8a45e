// The radiometric calibration's plan, on the white target with the painting taken down.
#include <algorithm>

#include "toile/acquisition/plan.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/drivers/arm_motion.h"

namespace toile::acquisition {

Status RadiometryScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.Positive("pattern_exposure_us", pattern_exposure_us);
  check.That(series_exposures_us.size() >= 3, "series_exposures_us",
             "must list three exposures at least (the response needs a series)");
  for (double e : series_exposures_us) check.Positive("series_exposures_us", e);
  for (double v : settings) check.InRange("settings", v, 1e-3, 1.0);
  return check.Positive("lamp_exposure_us", lamp_exposure_us)
      .InRange("lamp_intensity", lamp_intensity, 0.0, 1.0)
      .That(lamp_intensity > 0, "lamp_intensity", "must be above 0")
      .Done();
}

Status RadiometryPlanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(RadiometryScanOptions::Validate());
  return Check()
      .InOpenRange("white_target_albedo", white_target_albedo, 0.0, 1.0 + 1e-9)
      .InRange("lamp_stride", lamp_stride, 1, 1000)
      .Done();
}

namespace {

// Moves the lamp to `to` for `step` (unless it is recorded) and records it in `data` with the
// lamp's setting.
Status MoveLamp(const RadiometryScanOptions& options, ScanSteps& steps,
                const drivers::ArmPosition& to, const std::string& step, nlohmann::json& data) {
  data["arm"] = PositionJson(to);
  data["lamp_intensity"] = options.lamp_intensity;
  if (steps.done(step)) return Ok();
  return steps.MoveArm(to, data);
}

// The dark frame (shortest exposure) and the ambient frame (the lamp frames' exposure: the
// room's stray light), lamp off and projector dark; then the codes on the target's plane.
Status CaptureDarkAmbientAndCodes(const RadiometryScanOptions& options, ScanSteps& steps,
                                  const drivers::PatternSequence& patterns) {
  const ScanDevices devices = steps.devices();
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, steps.capture_timeout()));
  const double shortest =
      *std::min_element(options.series_exposures_us.begin(), options.series_exposures_us.end());
  TOILE_RETURN_IF_ERROR(
      steps.Capture("radiometry", "radiometry/dark", shortest, {{"kind", "dark"}}));
  TOILE_RETURN_IF_ERROR(steps.Capture("radiometry", "radiometry/ambient", options.lamp_exposure_us,
                                      {{"kind", "ambient"}}));
  TOILE_RETURN_IF_ERROR(steps.Finish());
  TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, steps.move_timeout()));
  TOILE_RETURN_IF_ERROR(
      steps.CapturePatterns("radiometry", "radiometry", int(patterns.patterns.size()),
                            {options.pattern_exposure_us}, {{"kind", "pattern"}}));
  TOILE_RETURN_IF_ERROR(steps.Finish());
  return devices.projector.ShowSolid(0, steps.capture_timeout());
}

// Under the zenith lamp: the exposure series (the camera's response), then each lamp setting
// (its output against its setting).
Status CaptureSeriesAndSettings(const RadiometryScanOptions& options, ScanSteps& steps) {
  const ScanDevices devices = steps.devices();
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
  for (size_t j = 0; j < options.series_exposures_us.size(); ++j) {
    const std::string step = fmt::format("radiometry/s{}", j);
    nlohmann::json data = {{"kind", "series"}};
    TOILE_RETURN_IF_ERROR(MoveLamp(options, steps, {0, 90}, step, data));
    TOILE_RETURN_IF_ERROR(
        steps.Capture("radiometry", step, options.series_exposures_us[j], std::move(data)));
  }
  for (size_t j = 0; j < options.settings.size(); ++j) {
    const std::string step = fmt::format("radiometry/i{}", j);
    const double setting = options.settings[j];
    nlohmann::json data = {{"kind", "setting"}};
    TOILE_RETURN_IF_ERROR(MoveLamp(options, steps, {0, 90}, step, data));
    data["lamp_intensity"] = setting;
    TOILE_RETURN_IF_ERROR(steps.Finish());
    TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, setting));
    TOILE_RETURN_IF_ERROR(steps.Capture("radiometry", step,
                                        options.lamp_exposure_us * options.lamp_intensity / setting,
                                        std::move(data)));
  }
  return steps.Finish();
}

}  // namespace

Status RunRadiometryScan(const RadiometryScanOptions& options, ScanDevices devices,
                         const drivers::PatternSequence& patterns,
                         const nlohmann::json& pattern_descriptor,
                         const std::vector<drivers::ArmPosition>& positions, double target_albedo,
                         const std::function<Status()>& place_target, RecordingWriter& writer,
                         const std::function<void(const ScanProgress&)>& progress,
                         std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (positions.empty())
    return MakeError(ErrorCode::kInvalidArgument, "a radiometry scan needs lamp positions");
  ScanSteps steps(devices, writer, options,
                  options.FrameCount(int(patterns.patterns.size()), int(positions.size())),
                  progress, std::move(stop));
  TOILE_RETURN_IF_ERROR(steps.AddStream("radiometry",
                                        {{"patterns", pattern_descriptor},
                                         {"exposures_us", {options.pattern_exposure_us}},
                                         {"target_albedo", target_albedo},
                                         {"lamp_positions", PositionsJson(positions)},
                                         {"lamp_intensity", options.lamp_intensity}},
                                        Identify::kCamera | Identify::kProjector | Identify::kArm));
  TOILE_RETURN_IF_ERROR(place_target());
  TOILE_RETURN_IF_ERROR(CaptureDarkAmbientAndCodes(options, steps, patterns));
  TOILE_RETURN_IF_ERROR(CaptureSeriesAndSettings(options, steps));
  // The lamp at every position of the plan at one exposure: its intensity and falloff.
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
  for (size_t l : drivers::TravelOrder(positions)) {
    const std::string step = fmt::format("radiometry/l{:03d}", l);
    nlohmann::json data = {{"kind", "lamp"}, {"light_index", l}};
    TOILE_RETURN_IF_ERROR(MoveLamp(options, steps, positions[l], step, data));
    TOILE_RETURN_IF_ERROR(
        steps.Capture("radiometry", step, options.lamp_exposure_us, std::move(data)));
  }
  TOILE_RETURN_IF_ERROR(steps.Finish());
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  Logger("acquisition")->info("radiometry scan into '{}' complete", writer.directory().string());
  return Ok();
}

namespace {

class RadiometryPlan : public ScanPlan {
 public:
  std::string_view name() const override { return "radiometry"; }
  std::string_view summary() const override {
    return "the white target: dark, codes, exposures, lamp settings, every lamp "
           "(plans.radiometry:)";
  }
  bool needs_operator() const override { return true; }
  std::string NextStep(const std::string& session) const override {
    return fmt::format(
        "add it to the calibration with `toile calibrate radiometry {} --calibration "
        "calibration.yaml --out calibration.yaml`",
        session);
  }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override {
    return in.plans.radiometry;
  }
  int FrameCount(const PlanInputs& in, int patterns) const override {
    return in.plans.radiometry.FrameCount(patterns, int(Lamps(in).size()));
  }
  nlohmann::json Targets(const PlanInputs& in) const override {
    return {{"white_target_albedo", in.plans.radiometry.white_target_albedo}};
  }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    const RadiometryPlanOptions& r = in.plans.radiometry;
    auto place = [&] {
      return c.person->Place({Placement::Kind::kWhiteTarget, 0, 1,
                              "take the painting down and put up the white target"},
                             c.stop);
    };
    return RunRadiometryScan(r, c.devices, c.patterns.sequence, c.patterns.descriptor, Lamps(in),
                             r.white_target_albedo, place, c.writer, c.progress, c.stop);
  }

  static std::vector<drivers::ArmPosition> Lamps(const PlanInputs& in) {
    return EveryNth(in.scan.LampPositions(), in.plans.radiometry.lamp_stride);
  }
};

}  // namespace

std::unique_ptr<ScanPlan> MakeRadiometryPlan() { return std::make_unique<RadiometryPlan>(); }

}  // namespace toile::acquisition
