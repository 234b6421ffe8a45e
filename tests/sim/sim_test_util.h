#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <utility>

#include "toile/processing/structured_light/patterns.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"
#include "toile/sim/scan.h"

namespace toile::sim::testing {

inline std::string SmallRigPath() { return std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml"; }

inline SimRigOptions SmallRig() {
  auto rig = LoadSimRig(SmallRigPath());
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : SimRigOptions{};
}

// The structured-light sequence `options.scan` describes, and its descriptor.
inline std::pair<drivers::PatternSequence, processing::PatternDescriptor> Patterns(const SimRigOptions& options) {
  processing::PatternOptions po;
  po.width = options.projector.intrinsics.width;
  po.height = options.projector.intrinsics.height;
  po.phase_steps = options.scan.phase_steps;
  po.phase_period_px = options.scan.phase_period_px;
  auto descriptor = processing::DescribePatterns(po);
  EXPECT_TRUE(descriptor) << descriptor.error().message();
  drivers::PatternSequence sequence{"test", {}};
  for (int i = 0; i < descriptor->size(); ++i) sequence.patterns.push_back(processing::RenderPattern(*descriptor, i));
  return {std::move(sequence), *descriptor};
}

// Runs `options.scan` on simulated devices over `world` into a new recording at `out`, with the
// structured-light sequence the scan options describe; returns its pattern descriptor.
inline processing::PatternDescriptor ScanInto(const SimRigOptions& options, const std::shared_ptr<SimWorld>& world,
                                              const std::filesystem::path& out) {
  SimDeviceOptions device{"sim", SmallRigPath(), "TEST", {}};
  SimCamera camera(world, device);
  SimProjector projector(world, device);
  SimLightArm arm(world, device);
  auto [sequence, descriptor] = Patterns(options);
  auto writer = RecordingWriter::Create(out, StartDoc{});
  EXPECT_TRUE(writer) << writer.error().message();
  auto status = RunScan(options.scan, {camera, projector, arm}, sequence, descriptor.ToJson(), *writer);
  EXPECT_TRUE(status) << status.error().message();
  EXPECT_TRUE(writer->Stop(ExitStatus::kSuccess));
  return descriptor;
}

}  // namespace toile::sim::testing
