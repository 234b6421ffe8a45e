#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>

#include "toile/core/calibration.h"
#include "toile/sim/rig.h"
#include "toile/sim/world.h"

namespace toile::calibration::testing {

// The calibration tests' rig (tests/calibration/data/calibration-rig.yaml).
inline sim::SimRigOptions CalibrationRig() {
  auto rig = sim::LoadSimRig(std::string(TOILE_SOURCE_DIR) +
                             "/tests/calibration/data/calibration-rig.yaml");
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : sim::SimRigOptions{};
}

// The verify plan on the simulated rig into `out` (verify_test.cc).
void VerifyScanInto(const sim::SimRigOptions& rig, const std::shared_ptr<sim::SimWorld>& world,
                    const std::filesystem::path& out);
// The verification with the calibration measured from `rig`'s own captures (verify_test.cc).
void CheckTheVerification(const sim::SimRigOptions& rig,
                          const std::shared_ptr<sim::SimWorld>& world,
                          const RigCalibration& measured, const std::filesystem::path& dir);

// The measured calibration against the world's truth: the intrinsics, projector_from_camera and
// the canvas as a geometry scan measures it (lens_test.cc).
void CheckTheCanvasMeasuredWith(const RigCalibration& measured, sim::SimWorld& world,
                                const char* lens);

}  // namespace toile::calibration::testing
