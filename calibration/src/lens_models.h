// The lens models chosen by the board poses the fit does not see (LensModelSelection).
#pragma once

#include <optional>
#include <vector>

#include "device_fit.h"
#include "toile/core/calibration.h"

namespace toile::calibration {

// One board pose as both devices saw it: the same corners in camera and in projector pixels.
struct JointView {
  Correspondences camera, projector;
};

struct LensModels {
  DistortionModel camera, projector;
  std::optional<HeldOutCheck> held_out;  // nullopt: too few poses to leave any out
};

// The options' models when lens_models.select is false, else the held-out reprojection's choice;
// either way the chosen pair's held-out board figures and the corners' reach, without the
// uncertainties (SetJackknife); none, with a warning, where the poses are too few or a fold
// cannot be fitted.
LensModels ChooseLensModels(const std::vector<JointView>& views, int camera_width,
                            int camera_height, int projector_width, int projector_height,
                            const CalibrationOptions& options);

// The rig refined with one fold of board poses left out.
struct FoldRig {
  PinholeIntrinsics camera, projector;
  Rigid3<frame::Projector, frame::Camera> projector_from_camera;
};

// The held-out check's uncertainties: the delete-a-group jackknife over the folds' rigs.
void SetJackknife(HeldOutCheck& check, const std::vector<FoldRig>& folds);

// A warning for each figure of `check` beyond its limit, saying which poses to add.
void WarnWhereUndetermined(const HeldOutCheck& check, const LensModelSelection& limits);

// "k1 k2 p1 p2" for a model with two radial terms and the tangential ones; "none" for none.
std::string DescribeModel(const DistortionModel& model);

}  // namespace toile::calibration
