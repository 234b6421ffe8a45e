#include "toile/daemon/stages.h"

#include <fmt/chrono.h>

#include <ctime>

#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/figures.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::daemon {

namespace fs = std::filesystem;

namespace {

Status MakeDirectory(const fs::path& directory) {
  std::error_code ec;
  fs::create_directories(directory, ec);
  if (ec)
    return MakeError(ErrorCode::kIo, "cannot create '{}': {}", directory.string(), ec.message());
  return Ok();
}

}  // namespace

Result<DecodeSummary> RunDecodeStage(const fs::path& recording_dir,
                                     const RigCalibration& calibration,
                                     const processing::StructuredLightOptions& options,
                                     const DecodeOutputs& outputs, const StageControl& control) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(recording_dir));
  TOILE_RETURN_IF_ERROR(CheckFramesMatchCamera(recording, calibration.camera.width,
                                               calibration.camera.height, "the calibration"));
  TOILE_ASSIGN_OR_RETURN(
      processing::GeometryDecode decoded,
      processing::DecodeGeometryScan(recording, options.decode, control.progress, control.stop));
  TOILE_ASSIGN_OR_RETURN(processing::Map3D map, processing::Triangulate(decoded.merged, calibration,
                                                                        options.triangulation));
  TOILE_RETURN_IF_ERROR(processing::WriteMap(outputs.map, map));
  if (!outputs.ply.empty()) TOILE_RETURN_IF_ERROR(processing::WritePly(outputs.ply, map));
  if (!outputs.figures.empty())
    TOILE_RETURN_IF_ERROR(processing::WriteDecodeFigures(outputs.figures, decoded.merged, map));
  return DecodeSummary{int(decoded.per_exposure.size()),
                       double(map.ValidCount()) / double(map.valid.pixel_count())};
}

Status HeightfieldOptions::Validate() const {
  return Check().Nested("canvas", canvas.Validate()).Nested("relief", relief.Validate()).Done();
}

Result<HeightfieldSummary> RunHeightfieldStage(const fs::path& map_file,
                                               const HeightfieldOptions& options,
                                               const fs::path& out, const fs::path& figures) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_ASSIGN_OR_RETURN(processing::Map3D map, processing::ReadMap(map_file));
  auto extraction = processing::ExtractHeightfield(map, options.canvas);
  if (!extraction) return std::unexpected(extraction.error().WithContext(map_file.string()));
  TOILE_ASSIGN_OR_RETURN(processing::Relief relief,
                         processing::ClassifyRelief(extraction->heightfield, options.relief));
  TOILE_RETURN_IF_ERROR(MakeDirectory(out));
  TOILE_RETURN_IF_ERROR(
      processing::WriteHeightfield(out / "heightfield.exr", extraction->heightfield));
  if (extraction->surroundings.width() > 0) {
    TOILE_RETURN_IF_ERROR(
        processing::WriteHeightfield(out / "surroundings.exr", extraction->surroundings));
  }
  TOILE_RETURN_IF_ERROR(processing::WriteRelief(out / "relief.json", relief));
  TOILE_RETURN_IF_ERROR(WriteImage(out / "canvas_mask.png", extraction->mask.view()));
  if (!figures.empty())
    TOILE_RETURN_IF_ERROR(processing::WriteHeightfieldFigures(figures, *extraction, relief));
  const processing::Heightfield& hf = extraction->heightfield;
  HeightfieldSummary summary{
      hf.width(),           hf.height_texels(),  hf.pitch_mm, hf.max_height_mm,
      relief.bump_plane_mm, relief.boxes.size(), {},           extraction->size_mm,
      extraction->warnings};
  for (int n : {5, 10, 20, 50, 100})
    summary.boxes_by_cell.emplace_back(n, processing::CountBoxes(relief, n));
  return summary;
}

Result<processing::ReflectanceReport> RunFitStage(const FitInputs& inputs,
                                                  const RigCalibration& calibration,
                                                  const processing::ReflectanceOptions& options,
                                                  const fs::path& out, const fs::path& figures,
                                                  const StageControl& control) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_ASSIGN_OR_RETURN(processing::Heightfield hf,
                         processing::ReadHeightfield(inputs.heightfield / "heightfield.exr"));
  std::optional<processing::Heightfield> surroundings;
  if (fs::exists(inputs.heightfield / "surroundings.exr")) {
    TOILE_ASSIGN_OR_RETURN(surroundings,
                           processing::ReadHeightfield(inputs.heightfield / "surroundings.exr"));
  } else {
    Logger("processing")
        ->warn(
            "no surroundings.exr in '{}': the frame casts no shadow (run the heightfield "
            "stage again to write it)",
            inputs.heightfield.string());
  }
  // The geometry scan's own viewpoint, then the others with their poses.
  std::vector<std::pair<fs::path, Rigid3<frame::View, frame::Camera>>> sources{
      {inputs.recording, {}}};
  sources.insert(sources.end(), inputs.views.begin(), inputs.views.end());
  std::vector<std::unique_ptr<Recording>> recordings;
  std::vector<processing::ReflectanceView> views;
  for (const auto& [path, pose] : sources) {
    TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(path));
    TOILE_RETURN_IF_ERROR(CheckFramesMatchCamera(recording, calibration.camera.width,
                                                 calibration.camera.height, "the calibration"));
    recordings.push_back(std::make_unique<Recording>(std::move(recording)));
    views.push_back({recordings.back().get(), pose});
  }
  TOILE_ASSIGN_OR_RETURN(
      processing::ReflectanceResult result,
      processing::FitReflectance(views, hf, surroundings ? &*surroundings : nullptr, calibration,
                                 options, control.progress, control.stop));
  TOILE_RETURN_IF_ERROR(processing::WriteReflectance(out, result, options));
  if (!figures.empty())
    TOILE_RETURN_IF_ERROR(processing::WriteReflectanceFigures(figures, result.maps));
  return result.report;
}

Result<processing::CopySources> CopySourcesFromHeightfield(const fs::path& directory,
                                                           processing::Heightfield& storage) {
  TOILE_ASSIGN_OR_RETURN(storage, processing::ReadHeightfield(directory / "heightfield.exr"));
  processing::CopySources sources;
  sources.pitch_mm = storage.pitch_mm;
  sources.height = storage.height;
  sources.normal = storage.normal;
  sources.valid = storage.valid;
  sources.provenance["heightfield"] = directory.string();
  return sources;
}

Result<CopySummary> RunCopyStage(processing::CopySources sources, const fs::path& reflectance,
                                 const fs::path& out) {
  TOILE_ASSIGN_OR_RETURN(processing::ReflectanceMaps maps,
                         processing::ReadReflectanceMaps(reflectance));
  sources.rho_d = maps.rho_d;
  sources.rho_s = maps.rho_s;
  sources.lobe = maps.lobe;
  sources.fitted = maps.fitted;
  sources.provenance.emplace("reflectance", reflectance.string());
  sources.provenance["created"] =
      fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(std::time(nullptr)));
  TOILE_ASSIGN_OR_RETURN(processing::DigitalCopy copy, processing::AssembleCopy(sources));
  TOILE_ASSIGN_OR_RETURN(processing::CopyWriteReport written, processing::WriteCopy(out, copy));
  return CopySummary{copy.manifest.width, copy.manifest.height, copy.boxes.size(),
                     copy.manifest.bump_plane_mm, std::move(written)};
}

}  // namespace toile::daemon
