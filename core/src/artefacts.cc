#include "toile/core/artefacts.h"

#include "toile/core/validate.h"

namespace toile {

Status VerifyArtefacts::Validate() const {
  return Check()
      .Positive("sphere_diameter_mm", sphere_diameter_mm)
      .Positive("ball_bar_sphere_diameter_mm", ball_bar_sphere_diameter_mm)
      .That(ball_bar_length_mm > ball_bar_sphere_diameter_mm, "ball_bar_length_mm",
            "must exceed the spheres' diameter (it is the distance between their centres)")
      .Positive("flat_size_mm", flat_size_mm[0])
      .Positive("flat_size_mm", flat_size_mm[1])
      .Done();
}

Status VerifyTolerances::Validate() const {
  return Check()
      .Positive("depth_range_mm", depth_range_mm[0])
      .That(depth_range_mm[1] > depth_range_mm[0], "depth_range_mm",
            "must be [near, far] with far beyond near")
      .Positive("pf_um", pf_um)
      .Positive("ps_um", ps_um)
      .Positive("sd_um", sd_um)
      .Positive("f_um", f_um)
      .Done();
}

}  // namespace toile
