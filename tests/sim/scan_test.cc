#include "toile/sim/scan.h"

#include <gtest/gtest.h>

#include <fstream>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/sim/devices.h"

namespace toile::sim {
namespace {

struct Rig {
  std::shared_ptr<SimWorld> world;
  std::unique_ptr<SimCamera> camera;
  std::unique_ptr<SimProjector> projector;
  std::unique_ptr<SimLightArm> arm;
};

Rig MakeRig(const SimRigOptions& options) {
  Rig rig;
  auto world = SimWorld::Create(options);
  EXPECT_TRUE(world);
  rig.world = *world;
  SimDeviceOptions device{"sim", testing::SmallRigPath(), "S", {}};
  rig.camera = std::make_unique<SimCamera>(rig.world, device);
  rig.projector = std::make_unique<SimProjector>(rig.world, device);
  rig.arm = std::make_unique<SimLightArm>(rig.world, device);
  return rig;
}

TEST(Scan, WritesGeometryAndReflectanceRecording) {
  toile::testing::TempDir dir;
  const auto options = testing::SmallRig();
  Rig rig = MakeRig(options);
  auto [patterns, pattern_descriptor] = testing::Patterns(options);
  const nlohmann::json descriptor = pattern_descriptor.ToJson();
  auto writer = RecordingWriter::Create(dir / "s", StartDoc{});
  ASSERT_TRUE(writer);
  int last = 0;
  auto status = RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor, *writer,
                        [&](const ScanProgress& p) { last = p.done; });
  ASSERT_TRUE(status) << status.error().message();
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  const int expected = options.scan.FrameCount(int(patterns.patterns.size()));
  EXPECT_EQ(last, expected);
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  ASSERT_EQ(int(rec->events.size()), expected);
  const DescriptorDoc* geometry = rec->FindStream("geometry");
  ASSERT_NE(geometry, nullptr);
  auto parsed = processing::PatternDescriptor::FromJson(geometry->configuration["patterns"]);
  ASSERT_TRUE(parsed) << parsed.error().message();
  EXPECT_EQ(parsed->size(), int(patterns.patterns.size()));
  const size_t exposures = options.scan.reflectance_exposures_us.size();
  const EventDoc& ambient = rec->events[patterns.patterns.size()];
  EXPECT_EQ(ambient.stream, "reflectance");
  EXPECT_EQ(ambient.data["kind"], "ambient");
  const EventDoc& first_light = rec->events[patterns.patterns.size() + exposures];
  EXPECT_EQ(first_light.stream, "reflectance");
  EXPECT_EQ(first_light.data["kind"], "lamp");
  EXPECT_EQ(first_light.data["arm"]["elevation_deg"], 30);
  EXPECT_NEAR(first_light.data["arm_reported"]["elevation_deg"].get<double>(), 30, 1e-9);
  EXPECT_TRUE(rec->LoadFrame(rec->events.back()));
}

// A scan interrupted mid-way (the journal cut mid-line, as a crash leaves it) and resumed holds
// the same steps as an uninterrupted one, each once.
TEST(Scan, ResumedScanHoldsEveryStepOnce) {
  toile::testing::TempDir dir;
  auto options = testing::SmallRig();
  options.scan.reflectance = false;
  Rig rig = MakeRig(options);
  auto [patterns, pattern_descriptor] = testing::Patterns(options);
  const nlohmann::json descriptor = pattern_descriptor.ToJson();
  {
    auto writer = RecordingWriter::Create(dir / "s", StartDoc{});
    ASSERT_TRUE(writer);
    std::stop_source stop;
    int frames = 0;
    auto status = RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor, *writer,
                          [&](const ScanProgress&) {
                            if (++frames == 5) stop.request_stop();
                          },
                          stop.get_token());
    ASSERT_FALSE(status);
    EXPECT_EQ(status.error().code(), ErrorCode::kCancelled);
  }
  {
    std::ofstream journal(dir / "s" / "journal.jsonl", std::ios::app);
    journal << R"({"name":"event","doc":{"seq_n)";
  }
  auto writer = RecordingWriter::Resume(dir / "s");
  ASSERT_TRUE(writer) << writer.error().message();
  const size_t before = writer->recording().events.size();
  EXPECT_GE(before, 5u);
  ASSERT_TRUE(RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor, *writer));
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec);
  EXPECT_EQ(rec->events.size(), patterns.patterns.size());
  EXPECT_EQ(rec->CompletedSteps().size(), patterns.patterns.size());
  for (size_t i = 0; i < rec->events.size(); ++i) {
    EXPECT_EQ(rec->events[i].step_id, fmt::format("geometry/p{:03d}/e0", i));
    EXPECT_EQ(rec->events[i].data["pattern_index"], i);
  }
}

}  // namespace
}  // namespace toile::sim
