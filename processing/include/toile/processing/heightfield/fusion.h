// Positions and normals fused (Nehab, Rusinkiewicz, Davis and Ramamoorthi, "Efficiently
// combining positions and normals for precise 3D geometry", SIGGRAPH 2005). The structured
// light's heights are right at low spatial frequencies and noisy at high ones; the photometric
// normals (reflectance/photometric.h) are the reverse. Two steps:
//  1. the measured normals' low frequencies are replaced by the positions': each is rotated by
//     the rotation that takes its Gaussian-smoothed field onto the heights' smoothed normals;
//  2. the heights that honour both, one sparse linear least-squares problem over the valid
//     texels: lambda sum (h - h_sl)^2 + sum over neighbouring pairs (n_z (h_b - h_a) + s n_t)^2,
//     n the pair's mean corrected normal, n_t its component along the pair, s the pitch.
// Solved by conjugate gradients from the structured light's heights (lambda keeps it well
// conditioned: tens of iterations whatever the grid's size).
// Where a camera's normals cannot be right the positions keep their say: no measured normal is
// used beside a cliff of the structured light's heights (its footprint holds the cliff's wall),
// none that disagrees grossly with the heights' own, and a pair whose two steps disagree far
// beyond the structured light's noise is down-weighted (Cauchy).
#pragma once

#include "toile/processing/heightfield/heightfield.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::processing {

struct FusionOptions {
  bool enabled = true;  // false: the structured light's heightfield is the copy's
  // lambda, the positions' weight against the normals': the heights govern the wavelengths
  // longer than about 2 pi / sqrt(lambda) texels (11 at 0.3), the normals the shorter ones.
  double position_weight = 0.3;
  double smoothing_texels = 4;  // sigma of step 1's low-pass
  // A measured normal further than this from the heights' own is not used (a texel whose
  // lamp samples were wrong: interreflection in a crevice, a shadow the rays missed).
  double max_disagreement_deg = 30;
  // A neighbouring pair whose structured-light step differs from its normals' step by d is
  // weighted 1 / (1 + (d / scale)^2), scale this many times the differences' robust spread
  // (1.4826 x their median): the normals give way where they cannot be right (a groove finer
  // than the camera resolves, a cliff). 0: every pair at full weight (Nehab's plain energy).
  double disagreement_scale = 3;
  // No measured normal is used within step_margin_texels of a step between neighbouring texels
  // of the structured light's heights taller than step_mm and than step_noise_factor times
  // those differences' robust spread (1.4826 x their median): the cliff's wall is in their
  // footprint, and a noisy scan's noise is no cliff. step_mm 0: none left out.
  double step_mm = 0.1;
  double step_noise_factor = 5;
  int step_margin_texels = 2;
  // The fused heightfield's normals: the corrected measured ones where they were used (true:
  // finer than the fused heights' own differences resolve), else those of the fused heights.
  bool measured_normals = true;
  double tolerance = 1e-7;  // conjugate gradients' relative residual
  int max_iterations = 2000;

  template <typename V>
  void Fields(V& v) {
    v("enabled", enabled);
    v("position_weight", position_weight);
    v("smoothing_texels", smoothing_texels);
    v("max_disagreement_deg", max_disagreement_deg);
    v("disagreement_scale", disagreement_scale);
    v("step_mm", step_mm);
    v("step_noise_factor", step_noise_factor);
    v("step_margin_texels", step_margin_texels);
    v("measured_normals", measured_normals);
    v("tolerance", tolerance);
    v("max_iterations", max_iterations);
  }
  Status Validate() const;
};

struct FusionReport {
  size_t texels = 0;                 // valid texels of the heightfield
  size_t normals = 0;                // of them, with a measured normal used
  size_t disagreeing = 0;            // measured normals left out (max_disagreement_deg)
  size_t near_steps = 0;             // measured normals left out beside a cliff (step_mm)
  double step_um = 0;                // the cliff's least step (step_mm, step_noise_factor)
  double correction_rms_deg = 0;     // step 1's rotations
  double step_scale_um = 0;          // the disagreement's scale (disagreement_scale)
  double height_change_rms_um = 0;   // fused against the structured light's heights
  double normal_change_rms_deg = 0;  // the fused normals against the structured light's
  int iterations = 0;
  double seconds = 0;
};

struct Fusion {
  Heightfield heightfield;  // the fused heights and normals; grid, frame and validity kept
  FusionReport report;
};

// `measured`: 3 channels on the heightfield's grid, unit normals in its canvas frame, NaN where
// none was measured (such texels keep their heights but for their neighbours' pull).
Result<Fusion> FusePositionsAndNormals(const Heightfield& positions, const Image<float>& measured,
                                       const FusionOptions& options);

// The map's points moved along their camera rays onto `heightfield`'s surface (bilinear between
// its texels), so that a fused heightfield is scored as the structured light's map is; a point
// off the heightfield's valid texels is kept as it was.
Map3D MapOnHeightfield(const Map3D& map, const Heightfield& heightfield);

}  // namespace toile::processing
