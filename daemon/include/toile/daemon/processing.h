// A session's processing: decode -> heightfield and boxes -> fusion with the photometric normals
// -> reflectance fit -> digital copy, each stage from the session's products on disk to the next
// (stages.h), its products stored with the session:
//
//   SESSION/products/map.exr  heightfield/  fused/  reflectance/  copy/  figures/  products.json
//
// The fused heightfield is the copy's; the structured light's stays in heightfield/ to compare.
//
// A stage writes into products/.partial/ and its product is renamed into place once whole, so a
// crash or a cancellation never leaves a half-written product under its final name. A session
// without a reflectance stream stops after the heightfield.
#pragma once

#include <filesystem>

#include "toile/daemon/jobs.h"
#include "toile/daemon/stages.h"

namespace toile::daemon {

struct ProcessingOptions {
  bool after_scan = true;  // toiled processes each session once its scan is complete
  bool figures = false;    // PNG pictures of every stage into products/figures/
  processing::StructuredLightOptions structured_light;
  HeightfieldOptions heightfield;
  processing::ReflectanceOptions reflectance;
  processing::FusionOptions fusion;
  // The copy's own classification (its bump plane just above the weave: docs/digital-copy.md).
  processing::ReliefOptions copy_relief = processing::CopyReliefDefaults();
  JobPoolOptions jobs;

  template <typename V>
  void Fields(V& v) {
    v("after_scan", after_scan);
    v("figures", figures);
    v("structured_light", structured_light);
    v("heightfield", heightfield);
    v("reflectance", reflectance);
    v("fusion", fusion);
    v("copy_relief", copy_relief);
    v("jobs", jobs);
  }
  Status Validate() const;
};

// Where a session's products are.
struct SessionProducts {
  std::filesystem::path root, map, heightfield, fused, reflectance, copy, figures, report;
  // The heightfield the fit and the copy use: the fused one, or the structured light's where
  // fusion is off.
  const std::filesystem::path& CopyHeightfield(bool fusion) const {
    return fusion ? fused : heightfield;
  }
  static SessionProducts Of(const std::filesystem::path& session);
};

struct ProcessingReport {
  DecodeSummary decode;
  HeightfieldSummary heightfield;
  std::optional<FuseSummary> fusion;  // absent: no reflectance stream, or fusion off
  std::optional<processing::ReflectanceReport> reflectance;  // absent: no reflectance stream
  std::optional<CopySummary> copy;
  std::vector<std::pair<std::string, double>> stage_seconds;
};

// The stages a session goes through (2 without a reflectance stream, else 5, or 4 without
// fusion).
int ProcessingStages(const Recording& recording, const ProcessingOptions& options);

// Runs every stage on `session` with `calibration` (it needs the camera and projector for the
// decoding, the arm and the radiometry for the fit), reporting each stage through `context`; the
// report is also written to products/products.json.
Result<ProcessingReport> ProcessSession(const std::filesystem::path& session,
                                        const RigCalibration& calibration,
                                        const ProcessingOptions& options, JobContext& context);

// ProcessSession as one job on a pool of its own (options.jobs), waited for: `on_progress` sees
// the job's stage and progress from its worker; `stop` cancels it at its next check. `job` is how
// it ended (succeeded, failed or cancelled), `report` is set when it succeeded.
struct ProcessedSession {
  JobInfo job;
  std::optional<ProcessingReport> report;
};
Result<ProcessedSession> ProcessSessionAndWait(
    const std::filesystem::path& session, const RigCalibration& calibration,
    const ProcessingOptions& options, std::stop_token stop = {},
    const std::function<void(const JobInfo&)>& on_progress = {});

}  // namespace toile::daemon
