#include "toile/daemon/stages.h"

#include <fmt/chrono.h>

#include <ctime>
#include <nlohmann/json.hpp>
#include <string_view>

#include "toile/core/config.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/reflectance/reflectance.h"
#include "toile/processing/structured_light/figures.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/painting.h"

namespace toile::daemon {

namespace fs = std::filesystem;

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
  using Directory = processing::HeightfieldDirectory;
  TOILE_RETURN_IF_ERROR(processing::WriteHeightfieldDirectory(out, extraction->heightfield,
                                                              &extraction->surroundings));
  TOILE_RETURN_IF_ERROR(processing::WriteRelief(out / Directory::kRelief, relief));
  TOILE_RETURN_IF_ERROR(WriteImage(out / Directory::kCanvasMask, extraction->mask.view()));
  if (!figures.empty())
    TOILE_RETURN_IF_ERROR(processing::WriteHeightfieldFigures(figures, *extraction, relief));
  const processing::Heightfield& hf = extraction->heightfield;
  HeightfieldSummary summary{
      hf.width(),           hf.height_texels(),  hf.pitch_mm, hf.max_height_mm,
      relief.bump_plane_mm, relief.boxes.size(), {},          extraction->size_mm,
      extraction->warnings};
  for (int n : {5, 10, 20, 50, 100})
    summary.boxes_by_cell.emplace_back(n, processing::CountBoxes(relief, n));
  return summary;
}

namespace {

// What a fit reads: the heightfield directory's heights and surroundings, and the recordings of
// every viewpoint (the geometry scan's own first, then the others with their poses).
struct LoadedFitInputs {
  processing::Heightfield heightfield;
  std::optional<processing::Heightfield> surroundings;
  std::vector<std::unique_ptr<Recording>> recordings;
  std::vector<processing::ReflectanceView> views;
};

Result<LoadedFitInputs> LoadFitInputs(const FitInputs& inputs, const RigCalibration& calibration) {
  LoadedFitInputs loaded;
  TOILE_ASSIGN_OR_RETURN(processing::HeightfieldDirectory directory,
                         processing::ReadHeightfieldDirectory(inputs.heightfield));
  loaded.heightfield = std::move(directory.heightfield);
  loaded.surroundings = std::move(directory.surroundings);
  if (!loaded.surroundings) {
    Logger("daemon.stages")
        ->warn(
            "no {} in '{}': the frame casts no shadow (run the heightfield stage again to write "
            "it)",
            processing::HeightfieldDirectory::kSurroundings, inputs.heightfield.string());
  }
  std::vector<std::pair<fs::path, Rigid3<frame::View, frame::Camera>>> sources{
      {inputs.recording, {}}};
  sources.insert(sources.end(), inputs.views.begin(), inputs.views.end());
  for (const auto& [path, pose] : sources) {
    TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(path));
    TOILE_RETURN_IF_ERROR(CheckFramesMatchCamera(recording, calibration.camera.width,
                                                 calibration.camera.height, "the calibration"));
    loaded.recordings.push_back(std::make_unique<Recording>(std::move(recording)));
    loaded.views.push_back({loaded.recordings.back().get(), pose});
  }
  return loaded;
}

Result<processing::ReflectanceResult> Fit(const LoadedFitInputs& in,
                                          const RigCalibration& calibration,
                                          const processing::ReflectanceOptions& options,
                                          const StageControl& control) {
  return processing::FitReflectance(in.views, in.heightfield,
                                    in.surroundings ? &*in.surroundings : nullptr, calibration,
                                    options, control.progress, control.stop);
}

// Normals as a picture: (1 + n) / 2 as RGB, upright (row 0 of the grid at the bottom).
Image<uint8_t> NormalPicture(const Image<float>& normals) {
  const int w = normals.width(), h = normals.height();
  Image<uint8_t> out(w, h, 3, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      for (int c = 0; c < 3; ++c) {
        const float n = normals(i, j, c);
        if (std::isfinite(n)) out(i, h - 1 - j, c) = uint8_t(std::lround(127.5f * (1 + n)));
      }
  return out;
}

}  // namespace

Result<processing::ReflectanceReport> RunFitStage(const FitInputs& inputs,
                                                  const RigCalibration& calibration,
                                                  const processing::ReflectanceOptions& options,
                                                  const fs::path& out, const fs::path& figures,
                                                  const StageControl& control) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_ASSIGN_OR_RETURN(LoadedFitInputs loaded, LoadFitInputs(inputs, calibration));
  TOILE_ASSIGN_OR_RETURN(processing::ReflectanceResult result,
                         Fit(loaded, calibration, options, control));
  TOILE_RETURN_IF_ERROR(processing::WriteReflectance(out, result, options));
  if (!figures.empty())
    TOILE_RETURN_IF_ERROR(processing::WriteReflectanceFigures(figures, result.maps));
  return result.report;
}

Result<FuseSummary> RunFuseStage(const FitInputs& inputs, const RigCalibration& calibration,
                                 const processing::ReflectanceOptions& reflectance,
                                 const processing::FusionOptions& fusion, const fs::path& out,
                                 const fs::path& figures, const StageControl& control) {
  TOILE_RETURN_IF_ERROR(reflectance.Validate());
  TOILE_RETURN_IF_ERROR(fusion.Validate());
  TOILE_ASSIGN_OR_RETURN(LoadedFitInputs loaded, LoadFitInputs(inputs, calibration));
  TOILE_ASSIGN_OR_RETURN(processing::ReflectanceResult first,
                         Fit(loaded, calibration, reflectance, control));
  TOILE_ASSIGN_OR_RETURN(
      processing::Fusion fused,
      processing::FusePositionsAndNormals(loaded.heightfield, first.maps.normal, fusion));
  TOILE_RETURN_IF_ERROR(processing::WriteHeightfieldDirectory(
      out, fused.heightfield, loaded.surroundings ? &*loaded.surroundings : nullptr));
  ExrWriteOptions exr;
  exr.attributes["toile:kind"] = "photometric-normals";
  exr.attributes["toile:frame"] = "canvas";
  TOILE_RETURN_IF_ERROR(
      WriteExr(out / "photometric_normals.exr", first.maps.normal.view(), {"nx", "ny", "nz"}, exr));
  const processing::FusionReport& r = fused.report;
  const nlohmann::json doc{{"kind", "toile-fusion"},
                           {"version", 1},
                           {"texels", r.texels},
                           {"normals", r.normals},
                           {"disagreeing", r.disagreeing},
                           {"near_steps", r.near_steps},
                           {"step_um", r.step_um},
                           {"step_scale_um", r.step_scale_um},
                           {"correction_rms_deg", r.correction_rms_deg},
                           {"height_change_rms_um", r.height_change_rms_um},
                           {"normal_change_rms_deg", r.normal_change_rms_deg},
                           {"iterations", r.iterations},
                           {"seconds", r.seconds},
                           {"options", ToJson(fusion)}};
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(out / "fusion.json", doc.dump(2) + "\n"));
  if (!figures.empty()) {
    TOILE_RETURN_IF_ERROR(CreateDirectories(figures));
    TOILE_RETURN_IF_ERROR(
        WriteImage(figures / "photometric_normals.png", NormalPicture(first.maps.normal).view()));
    TOILE_RETURN_IF_ERROR(WriteImage(figures / "structured_light_normals.png",
                                     NormalPicture(loaded.heightfield.normal).view()));
    TOILE_RETURN_IF_ERROR(
        WriteImage(figures / "fused_normals.png", NormalPicture(fused.heightfield.normal).view()));
  }
  return FuseSummary{r, first.report.photometric_normals, first.report.holdout_psnr_db};
}

Result<processing::CopySources> CopySourcesFromHeightfield(const fs::path& directory,
                                                           processing::Heightfield& storage) {
  TOILE_ASSIGN_OR_RETURN(storage, processing::ReadHeightfieldIn(directory));
  processing::CopySources sources;
  sources.pitch_mm = storage.pitch_mm;
  sources.height = storage.height;
  sources.normal = storage.normal;
  sources.valid = storage.valid;
  sources.provenance["heightfield"] = directory.string();
  return sources;
}

// RunCopyStage reads a truth directory's reflectance as a fit's: the two name the maps alike.
static_assert(
    std::string_view(sim::TruthDirectory::kRhoD) == processing::ReflectanceDirectory::kRhoD &&
    std::string_view(sim::TruthDirectory::kRhoS) == processing::ReflectanceDirectory::kRhoS &&
    std::string_view(sim::TruthDirectory::kLobe) == processing::ReflectanceDirectory::kLobe);

Result<processing::CopySources> CopySourcesFromTruth(const fs::path& directory,
                                                     processing::Heightfield& storage) {
  TOILE_ASSIGN_OR_RETURN(sim::TruthGeometry truth, sim::ReadTruthGeometry(directory));
  storage.pitch_mm = truth.pitch_mm;
  storage.height = std::move(truth.height);
  storage.normal = std::move(truth.normal);
  processing::CopySources sources;
  sources.pitch_mm = storage.pitch_mm;
  sources.height = storage.height;
  sources.normal = storage.normal;
  sources.provenance["source"] = "simulated ground truth: " + directory.string();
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
