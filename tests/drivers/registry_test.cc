#include "toile/drivers/registry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;

// The smallest light arm that exercises the registry's plumbing (real devices live in sim/
// and drivers/<name>/).
class FixedArm : public LightArm {
 public:
  explicit FixedArm(std::string serial) : serial_(std::move(serial)) {}
  DeviceIdentity Identity() const override {
    return {"fixed", "Toile", "Fixed arm", serial_, "nowhere"};
  }
  Status CheckHealth() override { return Ok(); }
  Status Reconnect(Milliseconds, std::stop_token) override { return Ok(); }
  ArmLimits Limits() const override { return {}; }
  Status Home(Milliseconds, std::stop_token) override { return Ok(); }
  Status MoveTo(const ArmPosition& target, Milliseconds, std::stop_token) override {
    return Limits().Contains(target);
  }
  Result<ArmStatus> GetStatus() override { return ArmStatus{}; }
  Status SetLamp(bool, double) override { return Ok(); }
  Status Stop() override { return Ok(); }
  Status EmergencyStop() override { return Ok(); }
  Status ClearEmergencyStop() override { return Ok(); }

 private:
  std::string serial_;
};

struct FixedArmOptions {
  std::string driver;
  std::string serial = "0";
  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v("serial", serial);
  }
  Status Validate() const { return Ok(); }
};

DeviceRegistry MakeRegistry() {
  DeviceRegistry registry;
  EXPECT_TRUE(registry.RegisterLightArm(
      "fixed", "an arm that never moves",
      [](const ConfigNode& section) -> Result<std::unique_ptr<LightArm>> {
        TOILE_ASSIGN_OR_RETURN(auto options, ReadConfig<FixedArmOptions>(section));
        if (options.serial == "absent") {
          return MakeError(ErrorCode::kNotFound, "no arm with serial 'absent' on the bus");
        }
        return std::make_unique<FixedArm>(options.serial);
      }));
  return registry;
}

ConfigNode Section(std::string_view yaml, std::string_view key) {
  auto root = ConfigNode::LoadString(yaml, "rig.yaml");
  EXPECT_TRUE(root);
  return root->Child(key);
}

TEST(Registry, CreatesByDriverName) {
  DeviceRegistry registry = MakeRegistry();
  auto arm = registry.CreateLightArm(Section("arm:\n  driver: fixed\n  serial: A7\n", "arm"));
  ASSERT_TRUE(arm) << arm.error().message();
  EXPECT_EQ((*arm)->Identity().serial, "A7");
  EXPECT_EQ((*arm)->Identity().Describe("light arm"),
            "fixed light arm 'Toile Fixed arm' (serial A7) at nowhere");
  ASSERT_EQ(registry.Drivers(DeviceKind::kLightArm).size(), 1u);
  EXPECT_TRUE(registry.Drivers(DeviceKind::kCamera).empty());
}

TEST(Registry, UnknownDriverNamesKeyLineAndListsKnownDrivers) {
  DeviceRegistry registry = MakeRegistry();
  auto arm = registry.CreateLightArm(Section("arm:\n  driver: modbus-xyz\n", "arm"));
  ASSERT_FALSE(arm);
  EXPECT_THAT(arm.error().message(), HasSubstr("rig.yaml:2:"));
  EXPECT_THAT(arm.error().message(), HasSubstr("arm.driver"));
  EXPECT_THAT(arm.error().message(), HasSubstr("no light arm driver 'modbus-xyz'"));
  EXPECT_THAT(arm.error().message(), HasSubstr("available: fixed"));
}

TEST(Registry, MissingDriverKeyAndBadDriverOptions) {
  DeviceRegistry registry = MakeRegistry();
  auto no_driver = registry.CreateLightArm(Section("arm:\n  serial: 3\n", "arm"));
  ASSERT_FALSE(no_driver);
  EXPECT_THAT(no_driver.error().message(), HasSubstr("missing required key 'driver'"));
  auto unknown_key =
      registry.CreateLightArm(Section("arm:\n  driver: fixed\n  seriall: 3\n", "arm"));
  ASSERT_FALSE(unknown_key);
  EXPECT_THAT(unknown_key.error().message(), HasSubstr("rig.yaml:3:"));
  EXPECT_THAT(unknown_key.error().message(), HasSubstr("unknown key 'arm.seriall'"));
}

TEST(Registry, OpenFailureSaysWhichDevice) {
  DeviceRegistry registry = MakeRegistry();
  auto arm = registry.CreateLightArm(Section("arm:\n  driver: fixed\n  serial: absent\n", "arm"));
  ASSERT_FALSE(arm);
  EXPECT_EQ(arm.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(arm.error().message(),
              HasSubstr("opening light arm 'fixed': no arm with serial 'absent'"));
}

TEST(Registry, DuplicateRegistrationIsRefused) {
  DeviceRegistry registry = MakeRegistry();
  auto again = registry.RegisterLightArm(
      "fixed", "again", [](const ConfigNode&) -> Result<std::unique_ptr<LightArm>> {
        return std::make_unique<FixedArm>("x");
      });
  EXPECT_FALSE(again);
}

TEST(Registry, HardwareDriversAreRegisteredAndTheirBadConfigsNamed) {
  DeviceRegistry registry;
  ASSERT_TRUE(RegisterHardwareDrivers(registry));
  std::vector<std::string> cameras, projectors, arms;
  for (const auto& d : registry.Drivers(DeviceKind::kCamera)) cameras.push_back(d.name);
  for (const auto& d : registry.Drivers(DeviceKind::kProjector)) projectors.push_back(d.name);
  for (const auto& d : registry.Drivers(DeviceKind::kLightArm)) arms.push_back(d.name);
  EXPECT_THAT(cameras, ::testing::UnorderedElementsAre("aravis", "v4l2"));
  EXPECT_THAT(projectors, ::testing::UnorderedElementsAre("display", "lightcrafter"));
  EXPECT_THAT(arms, ::testing::UnorderedElementsAre("modbus-tcp", "modbus-rtu"));
  auto typo = registry.CreateCamera(
      Section("camera:\n  driver: v4l2\n  device: /dev/video0\n  bufers: 4\n", "camera"));
  ASSERT_FALSE(typo);
  EXPECT_THAT(typo.error().message(), HasSubstr("rig.yaml:4"));
  EXPECT_THAT(typo.error().message(), HasSubstr("bufers"));
  auto port =
      registry.CreateLightArm(Section("arm:\n  driver: modbus-tcp\n  port: 70000\n", "arm"));
  ASSERT_FALSE(port);
  EXPECT_THAT(port.error().message(), HasSubstr("port"));
}

}  // namespace
}  // namespace toile::drivers
