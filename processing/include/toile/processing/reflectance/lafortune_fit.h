// The per-texel Lafortune fit (core/lafortune.h, gauge Cz = 1): f(v, l) = rho_d + rho_s (Cx vx lx
// + Cy vy ly + vz lz)^k, rho_d RGB and rho_s grey (or RGB), on one texel's reflectance samples.
//
// Variable projection: once the lobe (Cx, Cy, k) is fixed, rho_d and rho_s of each colour are a
// 2 x 2 linear least-squares problem (solved exactly, with rho >= 0), so the non-linear problem
// has three unknowns. Levenberg-Marquardt on them with analytic derivatives (Kaufman's
// approximation of the projected Jacobian), k = exp(s) kept in its bounds; Huber's loss by
// iteratively reweighted rounds; started from the best of a few mirror lobes. `FitLafortuneCeres`
// solves the same objective with a ceres::Problem per texel (autodiff, default options): the
// slow baseline it is measured against.
#pragma once

#include <span>

#include "toile/core/lafortune.h"
#include "toile/core/validate.h"

namespace toile::processing {

struct LafortuneFitOptions {
  int max_iterations = 25;   // Levenberg-Marquardt steps per robust round
  int robust_rounds = 3;     // reweighting rounds for Huber's loss (1: plain least squares)
  double loss_scale = 0.05;  // Huber's scale, in 1/sr: larger residuals count linearly
  double min_k = 1, max_k = 500;
  // |Cx|, |Cy| at most this. Beyond 1 the lobe rises towards grazing, |C|^k times its value at
  // the normal, which samples seen from near the normal barely tell; a texel whose noise took
  // it far beyond its neighbours' renders as a sparkle at the views the capture never had.
  // The simulated paints reach 1.31.
  double max_lobe_xy = 1.5;
  // Where the samples cannot tell Cx and Cy (a view along the normal sees only vx, vy ~ 0), they
  // stay near the mirror lobe's -1: a pull of this weight relative to the specular signal.
  double lobe_prior = 0.3;
  int min_samples = 8;  // fewer valid samples in every colour: the texel is not fitted
  // The lobe is kept only if it lowers the cost by more than this many times the noise's
  // variance per parameter it adds, times ln(values) (the Bayesian information criterion at 1);
  // otherwise the texel is diffuse (rho_s 0). 0: every lobe kept.
  double lobe_evidence = 1;
  // The lobe's peak over every lamp and view direction, rho_s max(|Cx|, |Cy|, 1)^k, at most this
  // many times the brightest sample of its colour: a highlight the lamp positions all missed,
  // or one at a view the capture never had, cannot be told from the data, only extrapolated.
  // 0: unbounded. Applied where the samples carry their views (vx, vy, vz).
  double max_peak_ratio = 10;
  // One rho_s for the three colours: the highlight of a dielectric (paint, varnish) has the
  // lamp's colour. Three rho_s per colour leave a lobe that one colour's noise shapes, which
  // renders as coloured sparkles; false for metals (gilding), whose highlight is coloured.
  bool grey_specular = true;

  template <typename V>
  void Fields(V& v) {
    v("max_iterations", max_iterations);
    v("robust_rounds", robust_rounds);
    v("loss_scale", loss_scale);
    v("min_k", min_k);
    v("max_k", max_k);
    v("max_lobe_xy", max_lobe_xy);
    v("lobe_prior", lobe_prior);
    v("min_samples", min_samples);
    v("lobe_evidence", lobe_evidence);
    v("max_peak_ratio", max_peak_ratio);
    v("grey_specular", grey_specular);
  }
  Status Validate() const;
};

// One texel's samples, structure of arrays: for sample i, the lobe's products
// (vx lx, vy ly, vz lz) in the texel's tangent frame, and the reflectance (1/sr) per colour,
// NaN where that colour was not measured.
struct TexelSamples {
  int count = 0;
  std::span<const float> px, py, pz;
  std::span<const float> value[3];
  std::span<const float> vx = {}, vy = {}, vz = {};  // the view per sample; empty: no peak bound
};

struct LafortuneFit {
  LafortuneMaterial material;
  double rms = 0;           // of the residuals over the samples used (1/sr)
  double cost = 0;          // the objective: Huber's loss over the samples, plus the lobe's prior
  double prior_weight = 0;  // the prior's weight, fixed at the start (both fits share it)
  int samples = 0;          // valid (sample, colour) values used
  int iterations = 0;       // Levenberg-Marquardt steps taken, over the rounds
  bool fitted = false;      // false: too few samples (material left at its defaults)
};

LafortuneFit FitLafortune(const TexelSamples& samples, const LafortuneFitOptions& options);
// The same objective solved by ceres::Solve per texel (the baseline), from the same start.
LafortuneFit FitLafortuneCeres(const TexelSamples& samples, const LafortuneFitOptions& options);

// The objective (Huber's loss and the prior) and plain RMS of `material` on `samples`, as both
// fits report them.
void ScoreLafortune(const TexelSamples& samples, const LafortuneFitOptions& options,
                    LafortuneFit& fit);

}  // namespace toile::processing
