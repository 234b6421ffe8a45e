// toile demo's renders of the copy against renders of the truth's copy, at the paper's views.
#include <numbers>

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

// The truth copy's camera and lamp in the copy's frame, through `copy_from_truth_copy` (a
// similarity): the same view of the same painting, so that the two renders compare pixel for
// pixel.
std::pair<render::Camera, render::Light> Registered(const render::Camera& camera,
                                                    const render::Light& light,
                                                    const Eigen::Matrix4d& copy_from_truth_copy) {
  const Eigen::Matrix3d linear = copy_from_truth_copy.topLeftCorner<3, 3>();
  const Eigen::Vector3d shift = copy_from_truth_copy.topRightCorner<3, 1>();
  render::Camera c = camera;
  c.eye = linear * camera.eye + shift;
  c.target = linear * camera.target + shift;
  c.up = (linear * camera.up).normalized();
  const Eigen::Vector3d d = (linear * light.Direction()).normalized();
  render::Light l;
  l.azimuth_deg = std::atan2(d.y(), d.x()) * 180 / std::numbers::pi;
  l.elevation_deg = std::asin(std::clamp(d.z(), -1.0, 1.0)) * 180 / std::numbers::pi;
  return {c, l};
}

}  // namespace

Result<nlohmann::json> RendersAgainstTruth(std::shared_ptr<const processing::DigitalCopy> copy,
                                           const fs::path& truth, const fs::path& truth_copy,
                                           const fs::path& figures,
                                           const Eigen::Matrix4d& truth_copy_from_copy) {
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
      const render::Camera camera = render::MakeCamera(*c.truth_copy, view, kWidth, kHeight);
      TOILE_ASSIGN_OR_RETURN(render::Frame truth_frame, c.truth->Render(camera, light, options));
      const auto [copy_camera, copy_light] =
          Registered(camera, light, truth_copy_from_copy.inverse());
      TOILE_ASSIGN_OR_RETURN(render::Frame measured_frame,
                             c.measured->Render(copy_camera, copy_light, options));
      const render::IsolatedPixels truth_pixels = render::FindIsolatedPixels(truth_frame, 1.0);
      const render::IsolatedPixels measured_pixels =
          render::FindIsolatedPixels(measured_frame, truth_pixels.max_excess);
      out.push_back({{"view", render::DistanceName(distance)},
                     {"angle", angle},
                     {"isolated_max_excess", measured_pixels.max_excess},
                     {"isolated_max_at", {measured_pixels.max_x, measured_pixels.max_y}},
                     {"truth_isolated_max_excess", truth_pixels.max_excess},
                     {"isolated_above_truth", measured_pixels.count},
                     {"psnr_db", render::Psnr(measured_frame, truth_frame)}});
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
