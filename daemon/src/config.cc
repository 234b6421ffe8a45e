#include "toile/daemon/config.h"

#include <chrono>
#include <nlohmann/json.hpp>

#include "toile/core/files.h"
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

Status ApiOptions::Validate() const {
  return Check()
      .NotEmpty("host", host)
      .InRange("port", port, 0, 65535)
      .InRange("max_body_kb", max_body_kb, 1, 1 << 20)
      .InRange("max_header_kb", max_header_kb, 1, 1024)
      .InRange("request_timeout_ms", request_timeout_ms, 100, 600000)
      .InRange("max_connections", max_connections, 1, 4096)
      .InRange("reserved_connections", reserved_connections, 1, 64)
      .InRange("max_event_streams", max_event_streams, 0, 4096)
      .Done();
}

Status DaemonConfig::Validate() const {
  return Check()
      .Nested("scan", scan.Validate())
      .Nested("plans", plans.Validate())
      .Nested("storage", storage.Validate())
      .Nested("recovery", recovery.Validate())
      .Nested("processing", processing.Validate())
      .Nested("api", api.Validate())
      .Nested("verification", verification.Validate())
      .Done();
}

Status VerificationGate::Validate() const {
  return toile::Check()
      .That(!required || !report.empty(), "report",
            "must name toile verify's report.json when required is true")
      .Positive("max_age_hours", max_age_hours)
      .Done();
}

Status VerificationGate::Check() const {
  if (!required) return Ok();
  const auto fail = [&](std::string_view why) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "verification.required: {}: {}; run the verify plan (plans.verify.quick: "
                     "true takes the ball bar once) and `toile verify SESSION --calibration FILE "
                     "--quick --out {}`",
                     report, why, std::filesystem::path(report).parent_path().string());
  };
  std::error_code error;
  const auto written = std::filesystem::last_write_time(report, error);
  if (error) return fail("no report");
  const double age_h = std::chrono::duration<double, std::ratio<3600>>(
                           std::filesystem::file_time_type::clock::now() - written)
                           .count();
  if (age_h > max_age_hours)
    return fail(fmt::format("{:.1f} hours old, beyond max_age_hours {:g}", age_h, max_age_hours));
  auto text = ReadFileText(report);
  if (!text) return fail(text.error().message());
  const nlohmann::json doc = nlohmann::json::parse(*text, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || doc.value("format", "") != "toile-verify")
    return fail("not a report of toile verify");
  if (!doc.value("pass", false)) {
    std::string why = "the rig failed";
    if (doc.contains("failures") && doc["failures"].is_array() && !doc["failures"].empty() &&
        doc["failures"][0].is_string())
      why += ": " + doc["failures"][0].get<std::string>();
    return fail(why);
  }
  return Ok();
}

Result<DaemonConfig> LoadDaemonConfig(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(DaemonConfig config, LoadConfigFile<DaemonConfig>(path));
  for (std::string* file : {&config.calibration, &config.storage.root, &config.api.token_file,
                            &config.verification.report}) {
    if (!file->empty() && std::filesystem::path(*file).is_relative())
      *file = (path.parent_path() / *file).string();
  }
  return config;
}

Result<RigCalibration> SessionCalibration(const DaemonConfig& config,
                                          const std::filesystem::path& session) {
  if (!config.calibration.empty()) return ReadCalibration(config.calibration);
  const std::filesystem::path simulated = session / "truth" / "calibration.yaml";
  if (std::filesystem::exists(simulated)) return ReadCalibration(simulated);
  return MakeError(ErrorCode::kNotFound,
                   "{}: no calibration to process it with: set `calibration:` in the rig's "
                   "configuration (toile calibrate writes one)",
                   session.string());
}

std::filesystem::path DefaultConfigPath() {
  std::filesystem::path installed = std::filesystem::path(TOILE_INSTALL_DATADIR) / "toile-sim.yaml";
  if (std::filesystem::exists(installed)) return installed;
  return std::filesystem::path(TOILE_SOURCE_DIR) / "etc" / "toile-sim.yaml";
}

std::filesystem::path DefaultWebRoot() {
  std::filesystem::path installed = std::filesystem::path(TOILE_INSTALL_DATADIR) / "web";
  if (std::filesystem::exists(installed / "index.html")) return installed;
  return std::filesystem::path(TOILE_SOURCE_DIR) / "daemon" / "web";
}

}  // namespace toile::daemon
