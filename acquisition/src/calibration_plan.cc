// The calibration plan: the board in each pose under every structured-light pattern.
#include "toile/acquisition/plan.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::acquisition {

Status CalibrationScanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CaptureSettingsOptions::Validate());
  Check check;
  check.That(!exposures_us.empty(), "exposures_us", "must list at least one exposure");
  for (double e : exposures_us) check.Positive("exposures_us", e);
  return check.Done();
}

Status CalibrationPlanOptions::Validate() const {
  TOILE_RETURN_IF_ERROR(CalibrationScanOptions::Validate());
  return Check().InRange("poses", poses, 3, 1000).Nested("board", board.Validate()).Done();
}

Status RunCalibrationScan(const CalibrationScanOptions& options, ScanDevices devices,
                          const drivers::PatternSequence& patterns,
                          const nlohmann::json& pattern_descriptor, const nlohmann::json& board,
                          int poses, const std::function<Status(int)>& place_board,
                          RecordingWriter& writer,
                          const std::function<void(const ScanProgress&)>& progress,
                          std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (poses < 1)
    return MakeError(ErrorCode::kInvalidArgument,
                     "a calibration scan needs at least one board pose");
  const int count = static_cast<int>(patterns.patterns.size());
  const int per_pose = count * static_cast<int>(options.exposures_us.size());
  ScanSteps steps(devices, writer, options, poses * per_pose, progress, std::move(stop));
  TOILE_RETURN_IF_ERROR(steps.AddStream("calibration",
                                        {{"patterns", pattern_descriptor},
                                         {"exposures_us", options.exposures_us},
                                         {"board", board},
                                         {"poses", poses}},
                                        Identify::kCamera | Identify::kProjector));
  TOILE_RETURN_IF_ERROR(devices.arm.SetLamp(false, 0));
  TOILE_RETURN_IF_ERROR(devices.projector.Prepare(patterns, steps.move_timeout()));
  for (int k = 0; k < poses; ++k) {
    const std::string prefix = fmt::format("calibration/b{:02d}", k);
    if (steps.PatternsDone(prefix, count, options.exposures_us)) continue;
    TOILE_RETURN_IF_ERROR(steps.Finish());
    TOILE_RETURN_IF_ERROR(place_board(k));
    TOILE_RETURN_IF_ERROR(steps.CapturePatterns("calibration", prefix, count, options.exposures_us,
                                                {{"pose_index", k}}));
  }
  TOILE_RETURN_IF_ERROR(steps.Finish());
  Logger("acquisition")
      ->info("calibration scan into '{}' complete: {} poses", writer.directory().string(), poses);
  return Ok();
}

namespace {

class CalibrationPlan : public ScanPlan {
 public:
  std::string_view name() const override { return "calibration"; }
  std::string_view summary() const override {
    return "the board in each pose under the codes (plans.calibration:)";
  }
  bool needs_operator() const override { return true; }
  std::string NextStep(const std::string& session) const override {
    return fmt::format(
        "compute the calibration with `toile calibrate projector {} --out calibration.yaml`",
        session);
  }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override {
    return in.plans.calibration;
  }
  int FrameCount(const PlanInputs& in, int patterns) const override {
    const auto& c = in.plans.calibration;
    return c.poses * patterns * static_cast<int>(c.exposures_us.size());
  }
  nlohmann::json Targets(const PlanInputs& in) const override {
    return {{"board", ToJson(in.plans.calibration.board)}};
  }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    const CalibrationPlanOptions& options = in.plans.calibration;
    auto place = [&](int k) {
      return c.person->Place(
          {Placement::Kind::kBoard, k, options.poses,
           fmt::format("put the calibration board in pose {} of {} (tilted, in another part of "
                       "the field), and leave it still",
                       k + 1, options.poses)},
          c.stop);
    };
    return RunCalibrationScan(options, c.devices, c.patterns.sequence, c.patterns.descriptor,
                              ToJson(options.board), options.poses, place, c.writer, c.progress,
                              c.stop);
  }
};

}  // namespace

std::unique_ptr<ScanPlan> MakeCalibrationPlan() { return std::make_unique<CalibrationPlan>(); }

}  // namespace toile::acquisition
