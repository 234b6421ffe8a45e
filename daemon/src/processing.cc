#include "toile/daemon/processing.h"

#include <fcntl.h>

#include <cerrno>
#include <chrono>
#include <cstdio>

#include "toile/core/files.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Status ProcessingOptions::Validate() const {
  return Check()
      .Nested("structured_light", structured_light.Validate())
      .Nested("heightfield", heightfield.Validate())
      .Nested("reflectance", reflectance.Validate())
      .Nested("fusion", fusion.Validate())
      .Nested("copy_relief", copy_relief.Validate())
      .Nested("jobs", jobs.Validate())
      .Done();
}

SessionProducts SessionProducts::Of(const fs::path& session) {
  const fs::path root = session / "products";
  return {
      root,          root / "map.exr", root / "heightfield",  root / "fused", root / "reflectance",
      root / "copy", root / "figures", root / "products.json"};
}

int ProcessingStages(const Recording& recording, const ProcessingOptions& options) {
  if (!recording.FindStream("reflectance")) return 2;
  return options.fusion.enabled ? 5 : 4;
}

namespace {

// A product is made under products/.partial/ and renamed into place once whole.
class Partial {
 public:
  static Result<Partial> In(const SessionProducts& products) {
    Partial p;
    p.directory_ = products.root / ".partial";
    std::error_code ec;
    fs::remove_all(p.directory_, ec);  // what a crash or a cancellation left
    fs::create_directories(p.directory_, ec);
    if (ec)
      return MakeError(ErrorCode::kIo, "cannot create '{}': {}", p.directory_.string(),
                       ec.message());
    return p;
  }
  fs::path For(const fs::path& product) const { return directory_ / product.filename(); }
  // Moves the finished product into place, made durable first. An earlier one (re-processing)
  // is exchanged with it in one rename, so that a crash leaves the old product or the new one,
  // never neither; the old one is removed after.
  Status Commit(const fs::path& product) const {
    const fs::path made = For(product);
    std::error_code ec;
    if (fs::is_directory(made, ec)) TOILE_RETURN_IF_ERROR(FsyncDirectory(made));
    const bool replacing = fs::exists(product, ec);
    if (replacing &&
        renameat2(AT_FDCWD, made.c_str(), AT_FDCWD, product.c_str(), RENAME_EXCHANGE) == 0) {
      fs::remove_all(made, ec);  // the old product, now where the new one was made
    } else {
      if (replacing) fs::remove_all(product, ec);  // a file system without RENAME_EXCHANGE
      if (std::rename(made.c_str(), product.c_str()) != 0)
        return std::unexpected(ErrnoError("move into place", product.string(), errno));
    }
    return FsyncDirectory(product.parent_path());
  }
  void Clean() const {
    std::error_code ec;
    fs::remove_all(directory_, ec);
  }

 private:
  fs::path directory_;
};

nlohmann::json ReportJson(const ProcessingReport& r) {
  nlohmann::json doc{
      {"decode", {{"exposures", r.decode.exposures}, {"valid_fraction", r.decode.valid_fraction}}},
      {"heightfield",
       {{"width", r.heightfield.width},
        {"height", r.heightfield.height},
        {"pitch_mm", r.heightfield.pitch_mm},
        {"max_height_mm", r.heightfield.max_height_mm},
        {"bump_plane_mm", r.heightfield.bump_plane_mm},
        {"boxes", r.heightfield.boxes},
        {"size_mm", r.heightfield.size_mm},
        {"warnings", r.heightfield.warnings}}}};
  if (r.fusion) {
    const auto& f = r.fusion->fusion;
    doc["fusion"] = {{"texels", f.texels},
                     {"photometric_normals", r.fusion->photometric_normals},
                     {"first_fit_holdout_psnr_db", r.fusion->first_fit_holdout_psnr_db},
                     {"normals_used", f.normals},
                     {"disagreeing", f.disagreeing},
                     {"near_steps", f.near_steps},
                     {"step_um", f.step_um},
                     {"correction_rms_deg", f.correction_rms_deg},
                     {"height_change_rms_um", f.height_change_rms_um},
                     {"normal_change_rms_deg", f.normal_change_rms_deg}};
  }
  if (r.reflectance) {
    const auto& f = *r.reflectance;
    doc["reflectance"] = {
        {"texels", f.texels},
        {"fitted", f.fitted},
        {"lights", f.lights},
        {"held_out_lights", f.held_out_lights},
        {"holdout_psnr_db",
         f.held_out_lights > 0 ? nlohmann::json(f.holdout_psnr_db) : nlohmann::json(nullptr)},
        {"rms_median", f.rms_median}};
  }
  if (r.copy) {
    doc["copy"] = {{"width", r.copy->width},
                   {"height", r.copy->height},
                   {"boxes", r.copy->boxes},
                   {"bytes", r.copy->written.total_bytes},
                   {"bytes_per_texel", r.copy->written.bytes_per_texel}};
  }
  for (const auto& [stage, seconds] : r.stage_seconds) doc["seconds"][stage] = seconds;
  return doc;
}

}  // namespace

Result<ProcessingReport> ProcessSession(const fs::path& session, const RigCalibration& calibration,
                                        const ProcessingOptions& options, JobContext& context) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(session));
  if (!recording.stop) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: the scan is not complete (interrupted or paused): resume it first",
                     session.string());
  }
  if (recording.stop->exit_status != ExitStatus::kSuccess) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: the scan ended with '{}' ({}): there is no whole scan to process",
                     session.string(), EnumToString(recording.stop->exit_status),
                     recording.stop->reason);
  }
  const SessionProducts products = SessionProducts::Of(session);
  TOILE_ASSIGN_OR_RETURN(Partial partial, Partial::In(products));
  const int stages = ProcessingStages(recording, options);
  auto log = Logger("daemon.processing");
  ProcessingReport report;
  auto figures = [&](const char* stage) {
    return options.figures ? products.figures / stage : fs::path();
  };
  // Runs one stage: `run` makes the product under .partial/, then it is moved into place.
  int index = 0;
  auto stage = [&](const char* name, const fs::path& product, auto run) -> Status {
    if (context.stop().stop_requested())
      return MakeError(ErrorCode::kCancelled, "{}: processing cancelled before {}",
                       session.string(), name);
    context.BeginStage(name, ++index, stages);
    const auto t0 = std::chrono::steady_clock::now();
    Status done = run(partial.For(product));
    if (!done) return std::unexpected(done.error().WithContext(fmt::format("{} stage", name)));
    TOILE_RETURN_IF_ERROR(partial.Commit(product));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    report.stage_seconds.emplace_back(name, seconds);
    log->info("{}: {} done in {:.1f} s", session.string(), name, seconds);
    return Ok();
  };

  TOILE_RETURN_IF_ERROR(stage("decode", products.map, [&](const fs::path& out) -> Status {
    TOILE_ASSIGN_OR_RETURN(report.decode,
                           RunDecodeStage(session, calibration, options.structured_light,
                                          {out, {}, figures("decode")}, context.Control()));
    return Ok();
  }));
  TOILE_RETURN_IF_ERROR(
      stage("heightfield", products.heightfield, [&](const fs::path& out) -> Status {
        TOILE_ASSIGN_OR_RETURN(
            report.heightfield,
            RunHeightfieldStage(products.map, options.heightfield, out, figures("heightfield")));
        return Ok();
      }));
  if (stages > 2) {
    const fs::path& heightfield = products.CopyHeightfield(options.fusion.enabled);
    if (options.fusion.enabled) {
      TOILE_RETURN_IF_ERROR(stage("fuse", products.fused, [&](const fs::path& out) -> Status {
        TOILE_ASSIGN_OR_RETURN(
            report.fusion,
            RunFuseStage({session, {}, products.heightfield}, calibration, options.reflectance,
                         options.fusion, out, figures("fusion"), context.Control()));
        return Ok();
      }));
    }
    TOILE_RETURN_IF_ERROR(stage("fit", products.reflectance, [&](const fs::path& out) -> Status {
      TOILE_ASSIGN_OR_RETURN(
          report.reflectance,
          RunFitStage({session, {}, heightfield}, calibration, options.reflectance, out,
                      figures("reflectance"), context.Control()));
      return Ok();
    }));
    TOILE_RETURN_IF_ERROR(stage("copy", products.copy, [&](const fs::path& out) -> Status {
      processing::Heightfield heights;
      TOILE_ASSIGN_OR_RETURN(processing::CopySources sources,
                             CopySourcesFromHeightfield(heightfield, heights));
      sources.relief = options.copy_relief;
      sources.provenance["tool"] = "toiled";
      sources.provenance["session"] = recording.start.uid;
      TOILE_ASSIGN_OR_RETURN(report.copy,
                             RunCopyStage(std::move(sources), products.reflectance, out));
      return Ok();
    }));
  } else {
    log->warn("{}: no reflectance stream: processed as far as the heightfield (no digital copy)",
              session.string());
  }
  partial.Clean();
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(products.report, ReportJson(report).dump(2) + "\n"));
  return report;
}

Result<ProcessedSession> ProcessSessionAndWait(
    const fs::path& session, const RigCalibration& calibration, const ProcessingOptions& options,
    std::stop_token stop, const std::function<void(const JobInfo&)>& on_progress) {
  ProcessedSession out;
  JobPool pool(options.jobs, on_progress);
  TOILE_ASSIGN_OR_RETURN(
      uint64_t id, pool.Submit("process " + session.string(), [&](JobContext& context) -> Status {
        TOILE_ASSIGN_OR_RETURN(out.report, ProcessSession(session, calibration, options, context));
        return Ok();
      }));
  std::stop_callback cancel(stop, [&] { (void)pool.Cancel(id); });
  TOILE_ASSIGN_OR_RETURN(out.job, pool.Wait(id));
  if (out.job.state != JobState::kSucceeded) out.report.reset();
  return out;
}

}  // namespace toile::daemon
