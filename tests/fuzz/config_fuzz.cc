// Configuration and calibration YAML: a file either fails with an error that names it, or gives
// options that pass their own validation.
#include "fuzz.h"
#include "toile/core/calibration.h"
#include "toile/daemon/config.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path path = toile::fuzz::Scratch() / "toiled.yaml";
  toile::fuzz::WriteFile(path, data, size);
  auto config = toile::daemon::LoadDaemonConfig(path);
  if (config)
    Require(config->Validate().has_value(), "a loaded configuration is valid");
  else
    Require(!config.error().message().empty(), "a refusal says why");
  auto calibration = toile::ReadCalibration(path);
  if (!calibration) Require(!calibration.error().message().empty(), "a refusal says why");
  return 0;
}
