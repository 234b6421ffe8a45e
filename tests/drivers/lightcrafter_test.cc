// The LightCrafter 4500 driver: the DLPC350 command layer against an emulated DLPC350 that
// checks every command, the HDMI side under Xvfb, and the real libusb path as far as a machine
// without the projector allows.
#include "lightcrafter/lightcrafter.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "dlpc350.h"
#include "open_descriptors.h"
#include "xvfb.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using testing::Mismatches;
using testing::Screenshot;
using testing::Xvfb;
using namespace std::chrono_literals;

constexpr int kWidth = 256, kHeight = 160;

struct Rig {
  Xvfb xvfb{kWidth, kHeight};
  sim::EmulatedDlpc350* dlpc = nullptr;  // owned by the projector

  Result<std::unique_ptr<LightCrafterProjector>> Open(LightCrafterOptions options = {}) {
    setenv("DISPLAY", xvfb.display().c_str(), 1);
    auto transport = std::make_unique<sim::EmulatedDlpc350>();
    dlpc = transport.get();
    return LightCrafterProjector::Open(std::move(options), std::move(transport));
  }
};

size_t IndexOf(const std::vector<uint16_t>& commands, Dlpc350Command c, size_t from = 0) {
  auto it = std::find(commands.begin() + from, commands.end(), static_cast<uint16_t>(c));
  return it - commands.begin();
}

TEST(LightCrafter, SetsUpTheVideoPortSequenceByTheRecipeAndShowsPatterns) {
  Rig rig;
  ASSERT_FALSE(rig.xvfb.display().empty()) << "Xvfb did not start";
  auto opened = rig.Open();
  ASSERT_TRUE(opened) << opened.error().message();
  LightCrafterProjector& projector = **opened;

  const auto state = rig.dlpc->state();
  EXPECT_FALSE(state.standby);
  EXPECT_TRUE(state.pattern_mode);
  EXPECT_EQ(state.source, 0);
  EXPECT_EQ(state.trigger_mode, 0);
  EXPECT_EQ(state.exposure_us, 16667u);
  EXPECT_EQ(state.period_us, 16667u);
  EXPECT_EQ(state.lut_entries, 1);
  ASSERT_EQ(state.pattern_lut.size(), 1u);
  const auto entry = Dlpc350LutEntry::Decode(state.pattern_lut[0]);
  EXPECT_EQ(entry.pattern, 0);  // the green channel
  EXPECT_EQ(entry.bit_depth, 8);
  EXPECT_EQ(entry.leds, 7);
  EXPECT_TRUE(entry.buffer_swap);
  EXPECT_EQ(state.trig_out1, (std::vector<uint8_t>{0, 0xBB, 0xBB}));
  EXPECT_TRUE(state.validated);
  EXPECT_TRUE(state.running);
  EXPECT_THAT(rig.dlpc->Violations(), ::testing::IsEmpty());
  // The recipe's order: stopped before anything changes, validated before it starts.
  const auto commands = rig.dlpc->Commands();
  const size_t stop = IndexOf(commands, Dlpc350Command::kPatternStartStop);
  EXPECT_LT(stop, IndexOf(commands, Dlpc350Command::kDisplayMode));
  const size_t validate = IndexOf(commands, Dlpc350Command::kLutValidate);
  EXPECT_LT(IndexOf(commands, Dlpc350Command::kMailboxData), validate);
  EXPECT_LT(validate, IndexOf(commands, Dlpc350Command::kPatternStartStop, stop + 1));

  PatternSequence sequence{"bars", {}};
  for (int k = 0; k < 3; ++k) {
    Image<uint8_t> p(kWidth, kHeight, 1);
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x)
        p(x, y) = static_cast<uint8_t>(((x >> (k + 3)) & 1) * 200 + y / 4);
    sequence.patterns.push_back(std::move(p));
  }
  ASSERT_TRUE(projector.Prepare(sequence, 5s));
  for (int k : {2, 0, 1}) {
    ASSERT_TRUE(projector.Show(k, 5s));
    EXPECT_EQ(Mismatches(Screenshot(rig.xvfb.display(), kWidth, kHeight), sequence.patterns[k]), 0);
  }
  EXPECT_TRUE(projector.SetTriggerOutput(TriggerMode::kHardware));
  EXPECT_EQ(projector.Identity().model, "DLP LightCrafter 4500");
}

TEST(LightCrafter, TimingIsCheckedBeforeSendingAndByTheController) {
  Rig rig;
  ASSERT_FALSE(rig.xvfb.display().empty());
  LightCrafterOptions close;
  close.frame_period_us = 8100;
  close.exposure_us = 8000;  // neither equal nor 230 us shorter
  auto refused = rig.Open(close);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("230 us"));

  LightCrafterOptions fast;
  fast.frame_period_us = fast.exposure_us = 4000;  // too short for 8-bit patterns
  auto rejected = rig.Open(fast);
  ASSERT_FALSE(rejected);
  EXPECT_THAT(rejected.error().message(), HasSubstr("rejected the pattern sequence"));
  EXPECT_THAT(rejected.error().message(), HasSubstr("too short for the bit depth"));
}

TEST(LightCrafter, UnpluggedIsReportedAndSetUpAgainOnReconnect) {
  Rig rig;
  ASSERT_FALSE(rig.xvfb.display().empty());
  auto opened = rig.Open();
  ASSERT_TRUE(opened) << opened.error().message();
  rig.dlpc->Unplug();
  auto health = (*opened)->CheckHealth();
  ASSERT_FALSE(health);
  EXPECT_EQ(health.error().code(), ErrorCode::kDisconnected);
  EXPECT_FALSE((*opened)->ShowSolid(255, 1s));
  EXPECT_FALSE((*opened)->Reconnect(300ms));
  rig.dlpc->Replug();  // powered up afresh: standby, no LUT
  ASSERT_TRUE((*opened)->Reconnect(5s));
  EXPECT_TRUE(rig.dlpc->state().running);
  EXPECT_TRUE((*opened)->ShowSolid(255, 1s));
  EXPECT_THAT(rig.dlpc->Violations(), ::testing::IsEmpty());
}

TEST(LightCrafter, PacketsSpanReportsAndNacksNameTheCommand) {
  Dlpc350Packet packet{false, true, false, 7, 0x1A34, std::vector<uint8_t>(100, 0x5A)};
  const auto reports = EncodeDlpc350(packet);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(Dlpc350ReportCount(reports[0]), 2);
  EXPECT_EQ(reports[0][0], 0x40);
  EXPECT_EQ(reports[0][4], 0x34);  // CMD3 first
  EXPECT_EQ(reports[0][5], 0x1A);
  auto decoded = DecodeDlpc350(reports, false);
  ASSERT_TRUE(decoded);
  EXPECT_EQ(decoded->command, 0x1A34);
  EXPECT_EQ(decoded->payload, packet.payload);
  EXPECT_FALSE(DecodeDlpc350(std::span(reports).first(1), false));

  Dlpc350 device(std::make_unique<sim::EmulatedDlpc350>(), 100ms);
  auto standby = device.Write(Dlpc350Command::kDisplayMode, {1});  // refused in standby
  ASSERT_FALSE(standby);
  EXPECT_THAT(standby.error().message(), HasSubstr("DISP_MODE"));
  EXPECT_THAT(standby.error().message(), HasSubstr("NACK"));
  auto big = device.Write(Dlpc350Command::kMailboxData, std::vector<uint8_t>(600));
  ASSERT_FALSE(big);
  EXPECT_THAT(big.error().message(), HasSubstr("512"));
}

TEST(LightCrafter, AbsentProjectorOverRealLibusbNamesVidPidAndTheUdevRule) {
  auto absent = OpenUsbHid(kLightCrafterVendor, kLightCrafterProduct);
  ASSERT_FALSE(absent) << "a LightCrafter is plugged into this machine?";
  EXPECT_THAT(absent.error().message(), HasSubstr("0451:6401"));
  if (absent.error().code() == ErrorCode::kNotFound) {
    EXPECT_THAT(absent.error().message(), HasSubstr("etc/udev/70-toile.rules"));
  }
}

// Run by CTest under umockdev-run with data/lightcrafter.umockdev: the device exists in sysfs
// and /dev as the kernel would show it, and the real libusb enumerates, opens and claims it.
// The mocked node answers no transfers: a transfer's failure must come back named.
TEST(LightCrafter, UnderUmockdevRealLibusbFindsOpensAndClaimsIt) {
  if (!std::getenv("UMOCKDEV_DIR")) GTEST_SKIP() << "runs under umockdev-run (its own CTest test)";
  auto opened = OpenUsbHid(kLightCrafterVendor, kLightCrafterProduct);
  ASSERT_TRUE(opened) << opened.error().message();
  EXPECT_EQ((*opened)->Describe(), "USB 0451:6401 bus 1 device 2");
  auto write = (*opened)->Write(HidReport{}, 200ms);
  ASSERT_FALSE(write);
  EXPECT_THAT(write.error().message(), HasSubstr("USB 0451:6401 bus 1 device 2"));
  auto other = OpenUsbHid(kLightCrafterVendor, 0x6402);
  ASSERT_FALSE(other);
  EXPECT_EQ(other.error().code(), ErrorCode::kNotFound);
  Dlpc350 device(std::move(*opened), 200ms);
  auto status = device.Read(Dlpc350Command::kMainStatus);
  ASSERT_FALSE(status);
  EXPECT_THAT(status.error().message(), HasSubstr("0451:6401"));
}

// libusb's context, device handle and claimed interface are given back on every close.
TEST(LightCrafter, UnderUmockdevAThousandOpensLeakNoDescriptor) {
  if (!std::getenv("UMOCKDEV_DIR")) GTEST_SKIP() << "runs under umockdev-run (its own CTest test)";
  auto first = OpenUsbHid(kLightCrafterVendor, kLightCrafterProduct);
  ASSERT_TRUE(first) << first.error().message();
  first->reset();
  const size_t before = testing::OpenDescriptors();
  for (int i = 0; i < 1000; ++i) {
    auto opened = OpenUsbHid(kLightCrafterVendor, kLightCrafterProduct);
    ASSERT_TRUE(opened) << "cycle " << i << ": " << opened.error().message();
  }
  EXPECT_EQ(testing::OpenDescriptors(), before);
}

}  // namespace
}  // namespace toile::drivers
