// The small simulated rig (tests/sim/data/small-rig.yaml) as the drivers' tests use it: one
// sample a pixel, so that its frames render fast.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "toile/sim/devices.h"
#include "toile/sim/rig.h"

namespace toile::testing {

inline const std::string kSmallRigPath =
    std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml";

inline std::shared_ptr<sim::SimWorld> SmallWorld() {
  auto rig = sim::LoadSimRig(kSmallRigPath);
  EXPECT_TRUE(rig) << rig.error().message();
  rig->camera.samples_per_pixel = 1;
  auto world = sim::SimWorld::Create(*rig);
  EXPECT_TRUE(world) << world.error().message();
  return *world;
}

// A simulated device of the small rig.
inline sim::SimDeviceOptions SmallRigDevice(std::string serial) {
  return {"sim", kSmallRigPath, std::move(serial), {}};
}

}  // namespace toile::testing
