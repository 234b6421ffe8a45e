// The acceptance test after VDI/VDE 2634 Part 2 (`toile verify`, docs/calibration.md): each
// position of the verify plan decoded and triangulated with the rig's calibration, the artefact
// found among the points and fitted (spheres and a plane, least squares, the worst 0.3 % of the
// points dropped as the guideline allows), and the quality parameters over the positions:
// probing errors PF (form) and PS (size) of the probing sphere, the sphere-spacing error SD of
// the ball bar, the flatness F of the optical flat, each against its maximum permissible error.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include "toile/core/artefacts.h"
#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::calibration {

struct VerifyOptions {
  processing::StructuredLightOptions structured_light;
  double max_step_mm = 1.0;        // neighbouring pixels further apart lie on different surfaces
  int edge_px = 2;                 // pixels this near a surface's edge are left out (mixed pixels)
  double max_incidence_deg = 70;   // sphere points seen or lit more obliquely are left out
  double outlier_sigmas = 4;       // the segmentation: robust sigmas from the robust fit
  double drop_fraction = 0.003;    // the worst points dropped from each fit (the guideline's 0.3 %)
  int min_points = 2000;           // an artefact measured on fewer points is refused
  double min_sphere_px = 40;       // a sphere's diameter in the image
  double max_flat_angle_deg = 60;  // the flat's normal against the camera's ray to it
  bool quick = false;              // the ball bar's first position only (the check before a scan)

  template <typename V>
  void Fields(V& v) {
    v("structured_light", structured_light);
    v("max_step_mm", max_step_mm);
    v("edge_px", edge_px);
    v("max_incidence_deg", max_incidence_deg);
    v("outlier_sigmas", outlier_sigmas);
    v("drop_fraction", drop_fraction);
    v("min_points", min_points);
    v("min_sphere_px", min_sphere_px);
    v("max_flat_angle_deg", max_flat_angle_deg);
    v("quick", quick);
  }
  Status Validate() const;
};

// A least-squares sphere of free radius (camera frame, mm) over the points kept.
struct SphereFit {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double diameter_mm = 0;
  double form_mm = 0;  // the range of the radial distances (PF of this sphere)
  double rms_mm = 0;   // their RMS: the noise the range is made of
  // Points kept, left out by the segmentation (outlier_sigmas), dropped by the guideline's 0.3 %.
  int points = 0, outliers = 0, dropped = 0;
};

// A least-squares plane.
struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  double flatness_mm = 0;                     // the range of the distances
  double rms_mm = 0;                          // their RMS
  double angle_deg = 0;                       // its normal against the camera's ray to the centroid
  int points = 0, outliers = 0, dropped = 0;  // as SphereFit's
};

enum class ArtefactKind { kSphere, kBallBar, kFlat };
std::string_view ArtefactName(ArtefactKind kind);  // "sphere", "ballbar", "flat" (the steps')

// One position's measurement, or why it could not be measured (error: names the position).
struct VerifyPosition {
  ArtefactKind artefact = ArtefactKind::kSphere;
  int index = 0;
  std::string error;
  std::vector<SphereFit> spheres;  // one (the probing sphere) or two (the ball bar)
  std::optional<PlaneFit> plane;
  // The figure of this position, µm: PF and PS for the sphere, SD for the ball bar, F for the flat.
  double pf_um = 0, ps_um = 0, sd_um = 0, f_um = 0;
  // Per camera pixel, the signed residual (mm) of each point kept, NaN elsewhere: the figure.
  Image<float> residual_mm;
  std::string Name() const;  // "ball bar position 3" (1-based, as the operator was told)
};

// A quality parameter: the worst over its artefact's positions, against its MPE.
struct VerifyFigure {
  std::string name;  // PF, PS, SD, F
  double value_um = 0;
  double mpe_um = 0;
  int positions = 0;           // measured (0: not measured, neither pass nor fail)
  std::string worst_position;  // where the worst was
  bool pass() const { return positions > 0 && std::abs(value_um) <= mpe_um; }
};

struct VerifyReport {
  VerifyArtefacts artefacts;
  VerifyTolerances tolerances;
  std::vector<VerifyPosition> positions;
  std::vector<VerifyFigure> figures;  // PF, PS, SD, F
  // The rig's scale error the ball bar shows: its measured lengths' mean against the certified
  // one, ppm (nullopt without a ball-bar position measured).
  std::optional<double> scale_ppm;
  // Every measured figure within its MPE and every position measured.
  bool pass() const;
  // What failed, one line each (a figure beyond its MPE, a position not measured).
  std::vector<std::string> Failures() const;
  nlohmann::json ToJson() const;
  std::string Table() const;
};

// Measures one position's artefact in its 3D map (camera frame): finds the spheres or the flat
// among the points and fits them. A sphere too small in the image, a flat seen at a grazing
// angle, an artefact outside the measuring volume (tolerances.depth_range_mm, the camera's and
// the projector's images) and too few points are reported in `error`, naming the position.
VerifyPosition MeasurePosition(const processing::Map3D& map, ArtefactKind artefact, int index,
                               const VerifyArtefacts& artefacts, const VerifyTolerances& tolerances,
                               const RigCalibration& calibration, const VerifyOptions& options);

// The whole test over a recording's "verify" stream (the verify plan). Errors: no verify stream,
// a stream without its artefacts or patterns, a position whose frames are missing.
// `progress(done, total)` per position.
Result<VerifyReport> Verify(const Recording& recording, const RigCalibration& calibration,
                            const VerifyOptions& options,
                            const std::function<void(int, int)>& progress = {},
                            std::stop_token stop = {});

// Writes report.json, report.txt (the table) and residuals_<artefact>KK.png per position (each
// point's residual on the camera image, the key from -MPE to +MPE) into `directory`.
Status WriteVerifyReport(const VerifyReport& report, const std::filesystem::path& directory);

}  // namespace toile::calibration
