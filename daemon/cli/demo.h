// toile demo's parts: the simulated rig's plans, the rig's calibration from its own captures.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>

#include "toile/core/calibration.h"
#include "toile/daemon/config.h"
#include "toile/daemon/session.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/sim/world.h"

namespace toile::cli {

// The simulated rig's plans as toiled's: its own scan, its calibration plans (the rig file's
// calibration_scan, arm_scan and radiometry_scan, every board pose and sphere position), its
// targets.
daemon::DaemonConfig PlansOf(const sim::SimRigOptions& rig);

// A session of `options` with a progress bar named `what`; a session that did not succeed is an
// error that names it.
Result<daemon::SessionReport> RunSessionShowingProgress(const daemon::DaemonConfig& config,
                                                        const daemon::SessionOptions& options,
                                                        const std::string& what);

struct DemoCalibration {
  std::filesystem::path file;  // the calibration written
  RigCalibration calibration;
  nlohmann::json summary;  // each figure against the simulator's truth, the frames, the time
};

// The calibration plans on the demo's rig through its peers (the board in each pose under the
// codes, the chrome sphere under every lamp position, the white target), each a session in
// `directory`; then the calibration from those recordings, as `toile calibrate` makes it,
// written to directory/calibration.yaml and compared with the simulator's. The painting is put
// back in `world` afterwards; the simulator moves the targets.
Result<DemoCalibration> CalibrateDemoRig(const daemon::DaemonConfig& config,
                                         const daemon::SessionOptions& like,
                                         const std::filesystem::path& directory,
                                         const std::shared_ptr<sim::SimWorld>& world);

// The copy `copy` and the copy of the simulator's truth in `truth` (assembled into
// `truth_copy`), rendered by the CPU reference at the views of the paper's Tables 1-2 (far,
// framed and close; front and grazing) under the default lamp. For each view: how far its most
// isolated pixel stands above its neighbours, in the copy and in the truth's copy, and how many
// of the copy's pixels stand out more than the truth's most isolated one (sparkles), and the
// PSNR of the copy's render against the truth's. The truth copy's camera frames both: the copy's
// render sees it through `truth_copy_from_copy`, which registers the copy onto the truth's.
// Pictures of both go to `figures` unless it is empty.
Result<nlohmann::json> RendersAgainstTruth(std::shared_ptr<const processing::DigitalCopy> copy,
                                           const std::filesystem::path& truth,
                                           const std::filesystem::path& truth_copy,
                                           const std::filesystem::path& figures,
                                           const Eigen::Matrix4d& truth_copy_from_copy);

}  // namespace toile::cli
