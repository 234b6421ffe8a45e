// The artefacts of an acceptance test after VDI/VDE 2634 Part 2 and the figures a rig is
// accepted with: the verify plan captures them, the simulator makes them, `toile verify`
// measures them (docs/calibration.md).
#pragma once

#include <array>

#include "toile/core/config.h"
#include "toile/core/error.h"

namespace toile {

// The verification's artefacts as their calibration certificates give them (VDI/VDE 2634 Part 2,
// docs/calibration.md): a matte probing sphere, a ball bar of two such spheres, an optical flat.
struct VerifyArtefacts {
  double sphere_diameter_mm = 20;           // the probing sphere
  double ball_bar_sphere_diameter_mm = 20;  // each sphere of the ball bar
  double ball_bar_length_mm = 80;           // between the ball bar's sphere centres
  std::array<double, 2> flat_size_mm{90, 60};

  template <typename V>
  void Fields(V& v) {
    v("sphere_diameter_mm", sphere_diameter_mm);
    v("ball_bar_sphere_diameter_mm", ball_bar_sphere_diameter_mm);
    v("ball_bar_length_mm", ball_bar_length_mm);
    v("flat_size_mm", flat_size_mm);
  }
  Status Validate() const;
};

// What the rig is accepted for: its measuring volume (the depths along the camera's axis, mm, in
// which every artefact position must lie) and the maximum permissible errors in it, micrometres.
struct VerifyTolerances {
  std::array<double, 2> depth_range_mm{410, 480};
  double pf_um = 20;  // probing error, form
  double ps_um = 10;  // probing error, size
  double sd_um = 20;  // sphere-spacing error
  double f_um = 20;   // flatness

  template <typename V>
  void Fields(V& v) {
    v("depth_range_mm", depth_range_mm);
    v("pf_um", pf_um);
    v("ps_um", ps_um);
    v("sd_um", sd_um);
    v("f_um", f_um);
  }
  Status Validate() const;
};

}  // namespace toile
