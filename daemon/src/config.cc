#include "toile/daemon/config.h"

#include "toile/core/validate.h"

namespace toile::daemon {

Status StorageOptions::Validate() const {
  return Check().NonNegative("margin_mb", margin_mb).Done();
}

Status RecoveryOptions::Validate() const {
  return Check()
      .Positive("reconnect_timeout_ms", reconnect_timeout_ms)
      .InRange("reconnects_per_call", reconnects_per_call, 0, 100)
      .Done();
}

Status DaemonConfig::Validate() const {
  return Check()
      .Nested("scan", scan.Validate())
      .Nested("storage", storage.Validate())
      .Nested("recovery", recovery.Validate())
      .Done();
}

Result<DaemonConfig> LoadDaemonConfig(const std::filesystem::path& path) {
  return LoadConfigFile<DaemonConfig>(path);
}

std::filesystem::path DefaultConfigPath() {
  const std::filesystem::path installed =
      std::filesystem::path(TOILE_INSTALL_DATADIR) / "toile-sim.yaml";
  if (std::filesystem::exists(installed)) return installed;
  return std::filesystem::path(TOILE_SOURCE_DIR) / "etc" / "toile-sim.yaml";
}

}  // namespace toile::daemon
