// The RTI community's models of a pixel's appearance under a directional light, as baselines
// for the Lafortune fit on held-out lights: PTM (Malzbender et al. 2001: a biquadratic in the
// light's lu, lv), HSH of orders 2 to 4 (Gautron et al. 2004: hemispherical harmonics, 4, 9 and
// 16 terms) and RBF interpolation over the light directions (Gaussian kernels, the default of
// CNR's relight). Each is linear in the pixel's values: its prediction at the held-out lights is
// one matrix applied to the fitted lights' values, the same for every pixel.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace toile::processing {

// The six PTM terms of a light direction: lu^2, lv^2, lu lv, lu, lv, 1.
Eigen::VectorXd PtmTerms(const Eigen::Vector3d& l);

struct RtiBasis {
  std::string name;         // "PTM", "HSH2", "HSH3", "HSH4", "RBF"
  std::string variant;      // RBF: the kernel's width
  int coefficients = 0;     // per pixel and colour (RBF: one weight per fitted light)
  Eigen::MatrixXd predict;  // held-out values = predict x fitted values (held x fitted)
};

// The bases for `fitted` and `held_out` light directions (unit, z up). RBF comes in a few
// kernel widths (multiples of the lights' mean nearest-neighbour angle): scored on the held-out
// lights, the best is RBF's, a choice made on the very lights it is scored on that favours it.
std::vector<RtiBasis> RtiBases(const std::vector<Eigen::Vector3d>& fitted,
                               const std::vector<Eigen::Vector3d>& held_out);

}  // namespace toile::processing
