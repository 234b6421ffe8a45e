#pragma once

#include <gtest/gtest.h>

#include "toile/sim/rig.h"

namespace toile::calibration::testing {

// The calibration tests' rig (tests/calibration/data/calibration-rig.yaml).
inline sim::SimRigOptions CalibrationRig() {
  auto rig = sim::LoadSimRig(std::string(TOILE_SOURCE_DIR) +
                             "/tests/calibration/data/calibration-rig.yaml");
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : sim::SimRigOptions{};
}

}  // namespace toile::calibration::testing
