// The framing plan: one frame under the projector's white light, lamp off, to check the framing
// and the focus before a long scan.
#include "toile/acquisition/plan.h"

namespace toile::acquisition {
namespace {

class FramingPlan : public ScanPlan {
 public:
  std::string_view name() const override { return "framing"; }
  std::string_view summary() const override {
    return "one frame under the projector's white, to check the framing and the focus";
  }
  std::string NextStep(const std::string& session) const override {
    return fmt::format("look at its frame, {}/frames/00000001_framing.png (or .tiff)", session);
  }
  const CaptureSettingsOptions& Settings(const PlanInputs& in) const override { return in.scan; }
  int FrameCount(const PlanInputs&, int) const override { return 1; }

 private:
  Status RunSteps(const PlanInputs& in, const ScanContext& c) const override {
    TOILE_RETURN_IF_ERROR(in.scan.Validate());
    ScanSteps steps(c.devices, c.writer, in.scan, 1, c.progress, c.stop);
    TOILE_RETURN_IF_ERROR(steps.AddStream("framing", nlohmann::json::object(),
                                          Identify::kCamera | Identify::kProjector));
    TOILE_RETURN_IF_ERROR(c.devices.arm.SetLamp(false, 0));
    TOILE_RETURN_IF_ERROR(c.devices.projector.ShowSolid(255, steps.capture_timeout()));
    TOILE_RETURN_IF_ERROR(
        steps.Capture("framing", "framing/white", in.scan.geometry_exposures_us.front(), {}));
    TOILE_RETURN_IF_ERROR(steps.Finish());
    return c.devices.projector.ShowSolid(0, steps.capture_timeout());
  }
};

}  // namespace

std::unique_ptr<ScanPlan> MakeFramingPlan() { return std::make_unique<FramingPlan>(); }

}  // namespace toile::acquisition
