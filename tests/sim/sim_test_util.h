#pragma once

#include <gtest/gtest.h>

#include "toile/sim/rig.h"

namespace toile::sim::testing {

inline std::string SmallRigPath() { return std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml"; }

inline SimRigOptions SmallRig() {
  auto rig = LoadSimRig(SmallRigPath());
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : SimRigOptions{};
}

}  // namespace toile::sim::testing
