#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/core.hpp>

#include "../core/test_dir.h"
#include "sim_test_util.h"
#include "toile/acquisition/plans.h"
#include "toile/processing/structured_light/patterns.h"
#include "toile/sim/devices.h"

namespace toile::sim {
namespace {

using namespace toile::acquisition;

struct Rig {
  std::shared_ptr<SimWorld> world;
  std::unique_ptr<SimCamera> camera;
  std::unique_ptr<SimProjector> projector;
  std::unique_ptr<SimLightArm> arm;
};

Rig MakeRig(const SimRigOptions& options, const SimFaults& camera_faults = {}) {
  Rig rig;
  auto world = SimWorld::Create(options);
  EXPECT_TRUE(world);
  rig.world = *world;
  SimDeviceOptions device{"sim", testing::SmallRigPath(), "S", {}};
  SimDeviceOptions camera = device;
  camera.faults = camera_faults;
  rig.camera = std::make_unique<SimCamera>(rig.world, camera);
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
  auto status = RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor,
                        *writer, [&](const ScanProgress& p) { last = p.done; });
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
    auto status = RunScan(
        options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor, *writer,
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
  const size_t before = writer->event_count();
  EXPECT_GE(before, 5u);
  ASSERT_TRUE(RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns, descriptor,
                      *writer));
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

// A camera that loses a frame now and then, or delivers one torn (GigE packets lost): each such
// step is captured again, with what the projector shows unchanged; past capture_retries the scan
// stops and names the step (the frames before it stay in the recording).
TEST(Scan, LostAndTornFramesAreCapturedAgain) {
  toile::testing::TempDir dir;
  auto options = testing::SmallRig();
  options.scan.reflectance = false;
  options.scan.capture_timeout_ms = 300;
  SimFaults faults;
  faults.drop_every_n = 7;
  faults.corrupt_every_n = 11;
  auto [patterns, pattern_descriptor] = testing::Patterns(options);
  const nlohmann::json descriptor = pattern_descriptor.ToJson();
  for (const auto& [name, with] : {std::pair{"s", faults}, std::pair{"faultless", SimFaults{}}}) {
    Rig rig = MakeRig(options, with);
    auto writer = RecordingWriter::Create(dir / name, StartDoc{});
    ASSERT_TRUE(writer);
    auto status = RunScan(options.scan, {*rig.camera, *rig.projector, *rig.arm}, patterns,
                          descriptor, *writer);
    ASSERT_TRUE(status) << status.error().message();
    ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  }
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  auto faultless = ReadRecording(dir / "faultless");
  ASSERT_TRUE(faultless) << faultless.error().message();
  ASSERT_EQ(faultless->events.size(), patterns.patterns.size());
  auto difference = [](const AnyImage& a, const AnyImage& b) {
    cv::Mat fa, fb;
    std::visit([&](const auto& im) { ToMat(im).convertTo(fa, CV_64F); }, a);
    std::visit([&](const auto& im) { ToMat(im).convertTo(fb, CV_64F); }, b);
    return cv::norm(fa, fb, cv::NORM_L1) / double(fa.total());
  };
  ASSERT_EQ(rec->events.size(), patterns.patterns.size());
  int retried = 0;
  int64_t sequence = -1;
  for (size_t i = 0; i < rec->events.size(); ++i) {
    const EventDoc& event = rec->events[i];
    EXPECT_EQ(event.step_id, fmt::format("geometry/p{:03d}/e0", i));
    EXPECT_EQ(event.data["pattern_index"], i);
    const int64_t s = event.data["camera_sequence"].get<int64_t>();
    EXPECT_GT(s, sequence) << "a frame taken twice at step " << event.step_id;
    sequence = s;
    retried += event.data.value("capture_attempts", 1) - 1;
    // The frame is of the pattern shown at its step: as a faultless camera's frame of that
    // step, up to the noise, and unlike the next step's.
    auto frame = rec->LoadFrame(event);
    auto same = faultless->LoadFrame(faultless->events[i]);
    auto next = faultless->LoadFrame(faultless->events[(i + 1) % rec->events.size()]);
    ASSERT_TRUE(frame && same && next);
    EXPECT_LT(difference(*frame, *same), 0.5 * difference(*frame, *next)) << event.step_id;
  }
  EXPECT_GE(retried, int(patterns.patterns.size()) / 11) << "no fault was injected";

  // With no retry, the first lost frame stops the scan at its step.
  options.scan.capture_retries = 0;
  Rig strict = MakeRig(options, faults);
  auto writer = RecordingWriter::Create(dir / "t", StartDoc{});
  ASSERT_TRUE(writer);
  auto status = RunScan(options.scan, {*strict.camera, *strict.projector, *strict.arm}, patterns,
                        descriptor, *writer);
  ASSERT_FALSE(status);
  EXPECT_THAT(status.error().message(), ::testing::HasSubstr("step 'geometry/p"));
  EXPECT_THAT(status.error().message(), ::testing::HasSubstr("capture_retries 0"));
  EXPECT_GT(writer->event_count(), 0u) << "the frames before it are kept";

  options.scan.capture_retries = 11;
  auto refused = options.scan.Validate();
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().key(), "capture_retries");
}

}  // namespace
}  // namespace toile::sim
