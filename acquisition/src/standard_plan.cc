// The standard plan (geometry, then reflectance) and its halves alone.
#include <cmath>

#include "toile/acquisition/plan.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/drivers/arm_motion.h"

namespace toile::acquisition {

Status HemisphereRing::Validate() const {
  return Check()
      .InRange("elevation_deg", elevation_deg, 0.0, 90.0)
      .InRange("count", count, 1, 1000)
      .Finite("azimuth_offset_deg", azimuth_offset_deg)
      .Done();
}

Status ScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.That(geometry || reflectance, "geometry", "a scan needs geometry or reflectance (or both)");
  check.That(!geometry || !geometry_exposures_us.empty(), "geometry_exposures_us",
             "must list at least one exposure");
  check.That(!reflectance || !reflectance_exposures_us.empty(), "reflectance_exposures_us",
             "must list at least one exposure");
  for (double e : geometry_exposures_us) check.Positive("geometry_exposures_us", e);
  for (double e : reflectance_exposures_us) check.Positive("reflectance_exposures_us", e);
  check.That(!reflectance || !rings.empty(), "rings",
             "must list at least one ring of lamp positions");
  for (size_t i = 0; i < rings.size(); ++i)
    check.Nested(fmt::format("rings[{}]", i), rings[i].Validate());
  return check.InRange("lamp_intensity", lamp_intensity, 0.0, 1.0).Done();
}

std::vector<drivers::ArmPosition> ScanOptions::LampPositions() const {
  std::vector<drivers::ArmPosition> positions;
  for (const auto& ring : rings) {
    for (int k = 0; k < ring.count; ++k) {
      double az = ring.azimuth_offset_deg + 360.0 * k / ring.count;
      az = std::fmod(az + 180.0, 360.0);
      if (az < 0) az += 360;
      positions.push_back({az - 180.0, ring.elevation_deg});
    }
  }
  return positions;
}

int ScanOptions::FrameCount(int patterns) const {
  int frames = 0;
  if (geometry) frames += patterns * static_cast<int>(geometry_exposures_us.size());
  if (reflectance)
    frames += static_cast<int>((LampPositions().size() + 1) * reflectance_exposures_us.size());
  return frames;
}

namespace {

// Every pattern at every exposure of the bracket, lamp off.
Status CaptureGeometry(const ScanOptions& options, ScanSteps& steps,
                       const drivers::PatternSequence& patterns,
                       const nlohmann::json& pattern_descriptor) {
  const ScanDevices devices = steps.devices();
  TOILE_RETURN_IF_ERROR(steps.AddStream(
      "geometry",
      {{"patterns", pattern_descriptor}, {"exposures_us", options.geometry_exposures_us}},
      Identify::kCamera | Identify::kProjector));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, steps.move_timeout()));
  return steps.CapturePatterns("geometry", "geometry", int(patterns.patterns.size()),
                               options.geometry_exposures_us, {});
}

// The room's stray light at each exposure (lamp off: the fit subtracts it), then every lamp
// position of the plan at every exposure, projector dark.
Status CaptureReflectance(const ScanOptions& options, ScanSteps& steps) {
  const ScanDevices devices = steps.devices();
  const auto positions = options.LampPositions();
  const auto& exposures = options.reflectance_exposures_us;
  TOILE_RETURN_IF_ERROR(steps.AddStream("reflectance",
                                        {{"exposures_us", exposures},
                                         {"lamp_positions", positions.size()},
                                         {"lamp_intensity", options.lamp_intensity}},
                                        Identify::kCamera | Identify::kArm));
  TOILE_RETURN_IF_ERROR(devices.projector.ShowSolid(0, steps.capture_timeout()));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, options.lamp_intensity));
  for (size_t e = 0; e < exposures.size(); ++e) {
    TOILE_RETURN_IF_ERROR(steps.Capture("reflectance", fmt::format("reflectance/ambient/e{}", e),
                                        exposures[e],
                                        {{"kind", "ambient"}, {"exposure_index", e}}));
  }
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(true, options.lamp_intensity));
  for (size_t k : drivers::TravelOrder(positions)) {
    bool moved = false;
    for (size_t e = 0; e < exposures.size(); ++e) {
      const std::string step = fmt::format("reflectance/l{:03d}/e{}", k, e);
      nlohmann::json data = {{"kind", "lamp"},
                             {"light_index", k},
                             {"exposure_index", e},
                             {"arm", PositionJson(positions[k])},
                             {"lamp_intensity", options.lamp_intensity}};
      if (!steps.done(step)) {
        TOILE_RETURN_IF_ERROR(moved ? steps.RecordArm(data) : steps.MoveArm(positions[k], data));
        moved = true;
      }
      TOILE_RETURN_IF_ERROR(steps.Capture("reflectance", step, exposures[e], std::move(data)));
    }
  }
  return devices.arm.SetLamp(false, options.lamp_intensity);
}

}  // namespace

Status RunScan(const ScanOptions& options, ScanDevices devices,
               const drivers::PatternSequence& patterns, const nlohmann::json& pattern_descriptor,
               RecordingWriter& writer, const std::function<void(const ScanProgress&)>& progress,
               std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  ScanSteps steps(devices, writer, options,
                  options.FrameCount(static_cast<int>(patterns.patterns.size())), progress,
                  std::move(stop));
  if (options.geometry)
    TOILE_RETURN_IF_ERROR(CaptureGeometry(options, steps, patterns, pattern_descriptor));
  if (options.reflectance) TOILE_RETURN_IF_ERROR(CaptureReflectance(options, steps));
  TOILE_RETURN_IF_ERROR(steps.Finish());
  Logger("acquisition")
      ->info("scan into '{}' complete: {} frames ({} captured again after a loss or a tear)",
             writer.directory().string(), writer.event_count(), steps.retried());
  return Ok();
}

namespace {

// standard: both halves; geometry or reflectance: one of them.
class StandardPlan : public ScanPlan {
 public:
  StandardPlan(std::string_view name, std::string_view summary, bool geometry, bool reflectance)
      : name_(name), summary_(summary), geometry_(geometry), reflectance_(reflectance) {}
  std::string_view name() const override { return name_; }
  std::string_view summary() const override { return summary_; }
  bool makes_a_copy() const override { return geometry_; }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override { return in.scan; }
  int FrameCount(const PlanInputs& in, int patterns) const override {
    return Options(in).FrameCount(patterns);
  }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    return RunScan(Options(in), c.devices, c.patterns.sequence, c.patterns.descriptor, c.writer,
                   c.progress, c.stop);
  }

  ScanOptions Options(const PlanInputs& in) const {
    ScanOptions scan = in.scan;
    scan.geometry = scan.geometry && geometry_;
    scan.reflectance = scan.reflectance && reflectance_;
    return scan;
  }
  std::string_view name_, summary_;
  bool geometry_, reflectance_;
};

}  // namespace

std::unique_ptr<ScanPlan> MakeStandardPlan() {
  return std::make_unique<StandardPlan>(
      "standard", "the geometry scan, then the reflectance scan (scan:)", true, true);
}
std::unique_ptr<ScanPlan> MakeGeometryPlan() {
  return std::make_unique<StandardPlan>(
      "geometry", "the structured-light patterns at every exposure, lamp off", true, false);
}
std::unique_ptr<ScanPlan> MakeReflectancePlan() {
  return std::make_unique<StandardPlan>(
      "reflectance", "the lamp at every position of the hemisphere plan, projector dark", false,
      true);
}

}  // namespace toile::acquisition
