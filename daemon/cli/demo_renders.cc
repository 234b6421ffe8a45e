// toile demo's renders of the copy against renders of the truth's copy, at the paper's views.
#include "demo.h"
#include "toile/core/image_io.h"
#include "toile/core/progress.h"
#include "toile/daemon/stages.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/render/renderer.h"

namespace toile::cli {
namespace {

namespace fs = std::filesystem;

struct Copies {
  std::unique_ptr<render::Renderer> measured, truth;
  std::shared_ptr<const processing::DigitalCopy> measured_copy, truth_copy;
};

Result<Copies> OpenCopies(std::shared_ptr<const processing::DigitalCopy> copy,
                          const fs::path& truth, const fs::path& truth_copy) {
  processing::Heightfield storage;
  TOILE_ASSIGN_OR_RETURN(processing::CopySources sources,
                         daemon::CopySourcesFromTruth(truth, storage));
  sources.provenance["tool"] = "toile demo";
  TOILE_RETURN_IF_ERROR(daemon::RunCopyStage(std::move(sources), truth, truth_copy));
  TOILE_ASSIGN_OR_RETURN(processing::DigitalCopy read, processing::ReadCopy(truth_copy));
  Copies c;
  c.measured_copy = std::move(copy);
  c.truth_copy = std::make_shared<const processing::DigitalCopy>(std::move(read));
  TOILE_ASSIGN_OR_RETURN(c.measured, render::MakeCpuRenderer(c.measured_copy));
  TOILE_ASSIGN_OR_RETURN(c.truth, render::MakeCpuRenderer(c.truth_copy));
  return c;
}

}  // namespace

Result<nlohmann::json> RendersAgainstTruth(std::shared_ptr<const processing::DigitalCopy> copy,
                                           const fs::path& truth, const fs::path& truth_copy,
                                           const fs::path& figures) {
  TOILE_ASSIGN_OR_RETURN(Copies c, OpenCopies(std::move(copy), truth, truth_copy));
  constexpr int kWidth = 800, kHeight = 600;
  const render::Light light;  // the renderer's default lamp
  const render::RenderOptions options;
  nlohmann::json out = nlohmann::json::array();
  ProgressBar bar("renders of the copy and of the truth's copy", 6);
  for (render::ViewDistance distance :
       {render::ViewDistance::kFar, render::ViewDistance::kFramed, render::ViewDistance::kClose}) {
    for (const auto& [angle, angle_deg] :
         {std::pair{"front", 0.0}, {"grazing", render::kGrazingDeg}}) {
      const render::ViewSpec view{.distance = distance, .angle_deg = angle_deg};
      const std::string name = fmt::format("{}_{}", render::DistanceName(distance), angle);
      TOILE_ASSIGN_OR_RETURN(
          render::Frame truth_frame,
          c.truth->Render(render::MakeCamera(*c.truth_copy, view, kWidth, kHeight), light,
                          options));
      TOILE_ASSIGN_OR_RETURN(
          render::Frame measured_frame,
          c.measured->Render(render::MakeCamera(*c.measured_copy, view, kWidth, kHeight), light,
                             options));
      const render::IsolatedPixels truth_pixels = render::FindIsolatedPixels(truth_frame, 1.0);
      const render::IsolatedPixels measured_pixels =
          render::FindIsolatedPixels(measured_frame, truth_pixels.max_excess);
      out.push_back({{"view", render::DistanceName(distance)},
                     {"angle", angle},
                     {"isolated_max_excess", measured_pixels.max_excess},
                     {"isolated_max_at", {measured_pixels.max_x, measured_pixels.max_y}},
                     {"truth_isolated_max_excess", truth_pixels.max_excess},
                     {"isolated_above_truth", measured_pixels.count}});
      if (!figures.empty()) {
        TOILE_RETURN_IF_ERROR(WriteImage(figures / ("copy_" + name + ".png"),
                                         render::ToPicture(measured_frame).view()));
        TOILE_RETURN_IF_ERROR(WriteImage(figures / ("truth_" + name + ".png"),
                                         render::ToPicture(truth_frame).view()));
      }
      bar.Update(int(out.size()), name);
    }
  }
  bar.Finish();
  return out;
}

}  // namespace toile::cli
