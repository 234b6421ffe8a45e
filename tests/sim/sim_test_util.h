#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <utility>
#include <vector>

#include "toile/acquisition/plans.h"
#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/processing/structured_light/triangulate.h"
#include "toile/sim/capture.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"
#include "toile/sim/scores.h"

namespace toile::sim::testing {

using acquisition::RunArmScan;
using acquisition::RunCalibrationScan;
using acquisition::RunRadiometryScan;
using acquisition::RunScan;
using acquisition::ScanDevices;

inline std::string SmallRigPath() {
  return std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml";
}

inline SimRigOptions SmallRig() {
  auto rig = LoadSimRig(SmallRigPath());
  EXPECT_TRUE(rig) << rig.error().message();
  return rig ? *rig : SimRigOptions{};
}

// The structured-light sequence `options.scan` describes, and its descriptor.
inline std::pair<drivers::PatternSequence, processing::PatternDescriptor> Patterns(
    const SimRigOptions& options) {
  processing::PatternOptions po;
  po.width = options.projector.intrinsics.width;
  po.height = options.projector.intrinsics.height;
  po.phase_steps = options.scan.phase_steps;
  po.phase_period_px = options.scan.phase_period_px;
  auto descriptor = processing::DescribePatterns(po);
  EXPECT_TRUE(descriptor) << descriptor.error().message();
  drivers::PatternSequence sequence{"test", {}};
  for (int i = 0; i < descriptor->size(); ++i)
    sequence.patterns.push_back(processing::RenderPattern(*descriptor, i));
  return {std::move(sequence), *descriptor};
}

// Runs `scan(devices, sequence, descriptor, writer)` on simulated devices over `world` into a
// new recording at `out`, with the structured-light sequence `options.scan` describes; returns
// its pattern descriptor.
template <typename Scan>
processing::PatternDescriptor RunOnSimDevices(const SimRigOptions& options,
                                              const std::shared_ptr<SimWorld>& world,
                                              const std::filesystem::path& out, Scan scan) {
  SimDeviceOptions device{"sim", SmallRigPath(), "TEST", {}};
  SimCamera camera(world, device);
  SimProjector projector(world, device);
  SimLightArm arm(world, device);
  auto [sequence, descriptor] = Patterns(options);
  auto writer = RecordingWriter::Create(out, StartDoc{});
  EXPECT_TRUE(writer) << writer.error().message();
  const Status status =
      scan(ScanDevices{camera, projector, arm}, sequence, descriptor.ToJson(), *writer);
  EXPECT_TRUE(status) << status.error().message();
  EXPECT_TRUE(writer->Stop(ExitStatus::kSuccess));
  return descriptor;
}

// The standard scan of `options` (see RunOnSimDevices).
inline processing::PatternDescriptor ScanInto(const SimRigOptions& options,
                                              const std::shared_ptr<SimWorld>& world,
                                              const std::filesystem::path& out) {
  return RunOnSimDevices(options, world, out,
                         [&](ScanDevices devices, const auto& sequence, const auto& descriptor,
                             RecordingWriter& writer) {
                           return RunScan(options.scan, devices, sequence, descriptor, writer);
                         });
}

// The calibration scan of `options` (its board poses, its calibration_scan options); the
// world's targets are left as they were.
inline void CalibrationScanInto(const SimRigOptions& options,
                                const std::shared_ptr<SimWorld>& world,
                                const std::filesystem::path& out) {
  const auto poses = options.BoardPoses();
  const TargetState before = world->renderer().targets();
  RunOnSimDevices(
      options, world, out,
      [&](ScanDevices devices, const auto& sequence, const auto& descriptor,
          RecordingWriter& writer) {
        return RunCalibrationScan(
            options.calibration_scan, devices, sequence, descriptor,
            options.targets.board.Describe(), int(poses.size()),
            [&](int k) { return world->SetTargets(TargetState::Board(poses[size_t(k)])); }, writer);
      });
  EXPECT_TRUE(world->SetTargets(before));
}

// The arm calibration scan of `options` (its sphere positions, the scan's hemisphere plan, its
// arm_scan options); the world's targets are left as they were.
inline void ArmScanInto(const SimRigOptions& options, const std::shared_ptr<SimWorld>& world,
                        const std::filesystem::path& out) {
  const auto spheres = options.SpherePositions();
  const TargetState before = world->renderer().targets();
  RunOnSimDevices(
      options, world, out,
      [&](ScanDevices devices, const auto&, const auto&, RecordingWriter& writer) {
        return RunArmScan(
            options.arm_scan, devices, options.scan.LampPositions(),
            options.targets.sphere_radius_mm, int(spheres.size()),
            [&](int k) { return world->SetTargets(TargetState::Sphere(spheres[size_t(k)])); },
            writer);
      });
  EXPECT_TRUE(world->SetTargets(before));
}

// The radiometry scan of `options` (the white target, the scan's hemisphere plan, its
// radiometry_scan options); the world's targets are left as they were.
inline void RadiometryScanInto(const SimRigOptions& options, const std::shared_ptr<SimWorld>& world,
                               const std::filesystem::path& out) {
  const TargetState before = world->renderer().targets();
  RunOnSimDevices(options, world, out,
                  [&](ScanDevices devices, const auto& sequence, const auto& descriptor,
                      RecordingWriter& writer) {
                    return RunRadiometryScan(
                        options.radiometry_scan, devices, sequence, descriptor,
                        options.scan.LampPositions(), options.targets.white_target_albedo,
                        [&] { return world->SetTargets(TargetState::WhiteTarget()); }, writer);
                  });
  EXPECT_TRUE(world->SetTargets(before));
}

// A 3D map against the truth (sim::ScoreMap) with the decoder's reasons for refusals.
inline MapScore ScoreMap(const processing::Map3D& map, const processing::ProjectorCoordinates& pc,
                         const TruePoints& truth) {
  return sim::ScoreMap(map.xyz, map.valid, truth, &pc.flags);
}

}  // namespace toile::sim::testing
