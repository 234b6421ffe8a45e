// etc/rig.example.yaml, the real rig's example, is valid with each of its drivers (the active
// sections and every commented alternative), checked by the drivers without opening anything
// (toiled --check-config); a bad value in it is refused by its key and line.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../core/test_dir.h"
#include "toile/daemon/config.h"
#include "toile/daemon/session.h"

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;

const fs::path kExample = fs::path(TOILE_SOURCE_DIR) / "etc" / "rig.example.yaml";

std::vector<std::string> Lines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The example with device `key`'s active section replaced by its commented alternative.
std::string WithAlternative(std::vector<std::string> lines, const std::string& key) {
  const std::string active = "  " + key + ":", alternative = "  # " + key + ": {";
  size_t a = lines.size(), b = lines.size();
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i] == active) a = i;
    if (lines[i].starts_with(alternative)) b = i;
  }
  EXPECT_LT(a, b) << key << ": an active section, then its alternative";
  if (a >= b || b == lines.size()) return {};
  lines[b] = "  " + lines[b].substr(4);  // uncommented
  lines.erase(lines.begin() + std::ptrdiff_t(a), lines.begin() + std::ptrdiff_t(b));
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  return text;
}

Result<DeviceDrivers> Check(const fs::path& file) {
  TOILE_ASSIGN_OR_RETURN(DaemonConfig config, LoadDaemonConfig(file));  // read and validated
  return CheckDevices(config);
}

TEST(ExampleConfig, EveryDriverSectionOfTheRealRigsExampleIsValid) {
  auto drivers = Check(kExample);
  ASSERT_TRUE(drivers) << drivers.error().message();
  EXPECT_EQ(drivers->camera, "aravis");
  EXPECT_EQ(drivers->projector, "lightcrafter");
  EXPECT_EQ(drivers->arm, "modbus-tcp");

  testing::TempDir dir;
  fs::copy_file(fs::path(TOILE_SOURCE_DIR) / "etc" / "arm-registers.yaml",
                dir / "arm-registers.yaml");
  const std::vector<std::string> lines = Lines(kExample);
  const std::vector<std::pair<std::string, std::string>> alternatives{
      {"camera", "v4l2"}, {"projector", "display"}, {"arm", "modbus-rtu"}};
  for (const auto& [key, driver] : alternatives) {
    const fs::path variant = dir / (key + ".yaml");
    std::ofstream(variant) << WithAlternative(lines, key);
    auto checked = Check(variant);
    ASSERT_TRUE(checked) << key << " " << driver << ": " << checked.error().message();
    const std::string got = key == "camera"      ? checked->camera
                            : key == "projector" ? checked->projector
                                                 : checked->arm;
    EXPECT_EQ(got, driver);
  }
}

TEST(ExampleConfig, ABadDeviceValueIsRefusedByItsKeyAndLine) {
  testing::TempDir dir;
  std::string text;
  int line_number = 0, bad_line = 0;
  for (std::string line : Lines(kExample)) {
    ++line_number;
    if (line.find("exposure_us: 16667") != std::string::npos) {
      line = "    exposure_us: 16600             # neither the period nor 230 us shorter";
      bad_line = line_number;
    }
    text += line + "\n";
  }
  ASSERT_GT(bad_line, 0);
  std::ofstream(dir / "rig.yaml") << text;
  auto checked = Check(dir / "rig.yaml");
  ASSERT_FALSE(checked);
  EXPECT_NE(checked.error().message().find("exposure_us"), std::string::npos)
      << checked.error().message();
  EXPECT_NE(checked.error().message().find(":" + std::to_string(bad_line) + ":"), std::string::npos)
      << checked.error().message();
}

}  // namespace
}  // namespace toile::daemon
