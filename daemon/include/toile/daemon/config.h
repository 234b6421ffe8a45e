// toiled's configuration: the rig's devices (each a driver section for the registry), the
// scan plan, storage and recovery. etc/toile-sim.yaml is the embedded default: the simulated rig.
//
//   devices:
//     camera: {driver: aravis, serial: "21874512"}
//     projector: {driver: lightcrafter, display: {monitor: HDMI-2}}
//     arm: {driver: modbus-tcp, host: 192.168.10.20, register_map: arm-registers.yaml}
//   scan: {geometry_exposures_us: [6000, 36000], rings: [{elevation_deg: 30, count: 8}]}
//   storage: {margin_mb: 512}
//   recovery: {reconnect_timeout_ms: 10000}
#pragma once

#include <filesystem>

#include "toile/acquisition/plan.h"
#include "toile/core/board.h"
#include "toile/core/config.h"
#include "toile/daemon/processing.h"

namespace toile::daemon {

struct DeviceSections {
  ConfigNode camera, projector, arm;

  template <typename V>
  void Fields(V& v) {
    v.Required("camera", camera);
    v.Required("projector", projector);
    v.Required("arm", arm);
  }
  Status Validate() const { return Ok(); }
};

struct StorageOptions {
  double margin_mb = 256;  // free space kept beyond the scan's estimate
  std::string root;        // the service's sessions (toiled --storage); relative: from this file

  template <typename V>
  void Fields(V& v) {
    v("margin_mb", margin_mb);
    v("root", root);
  }
  Status Validate() const;
};

// The control API (docs/api.md).
struct ApiOptions {
  std::string host = "127.0.0.1";  // loopback: reachable from this machine only
  int port = 8750;                 // 0: any free port
  int max_body_kb = 64;            // larger request bodies are refused (413)
  std::string token_file;          // empty: STORAGE/api-token
  // The names a request's Host header may give (with any port): DNS rebinding is refused (403).
  // Empty: localhost, 127.0.0.1, ::1 and `host`.
  std::vector<std::string> allowed_hosts;
  int max_header_kb = 32;          // the request's head (431 beyond)
  int request_timeout_ms = 10000;  // the whole request must arrive within (408)
  int max_connections = 128;       // served at once (503 beyond) ...
  int reserved_connections = 4;    // ... and these more, for the emergency stop only
  int max_event_streams = 32;      // GET /api/v1/events at once (503 beyond)
  // The dashboard's files, served at / and /ui/; empty: the installed ones (share/toile/web),
  // else the source tree's (daemon/web).
  std::string web_root;

  template <typename V>
  void Fields(V& v) {
    v("host", host);
    v("port", port);
    v("max_body_kb", max_body_kb);
    v("token_file", token_file);
    v("allowed_hosts", allowed_hosts);
    v("max_header_kb", max_header_kb);
    v("request_timeout_ms", request_timeout_ms);
    v("max_connections", max_connections);
    v("reserved_connections", reserved_connections);
    v("max_event_streams", max_event_streams);
    v("web_root", web_root);
  }
  Status Validate() const;
};

struct RecoveryOptions {
  double reconnect_timeout_ms = 10000;  // how long a scan waits for a device that went away
  int reconnects_per_call = 3;          // a call that keeps losing its device fails after these

  template <typename V>
  void Fields(V& v) {
    v("reconnect_timeout_ms", reconnect_timeout_ms);
    v("reconnects_per_call", reconnects_per_call);
  }
  Status Validate() const;
};

// A scan of a painting refused unless the rig's last verification passed (`toile verify`'s
// report.json, docs/calibration.md), recently enough: a rig that drifted is not trusted.
struct VerificationGate {
  bool required = false;
  std::string report;         // report.json; a relative path is taken from the file's directory
  double max_age_hours = 24;  // a report older than this is stale

  template <typename V>
  void Fields(V& v) {
    v("required", required);
    v("report", report);
    v("max_age_hours", max_age_hours);
  }
  Status Validate() const;
  // Ok when not required, else when the report says the rig passed and is fresh; or why not.
  Status Check() const;
};

struct DaemonConfig {
  DeviceSections devices;
  // The rig's calibration (toile calibrate writes it); a relative path is taken from the
  // configuration file's directory. Left out: the session's truth/calibration.yaml, which a
  // simulated camera writes (the simulator's exact calibration).
  std::string calibration;
  acquisition::ScanOptions scan;   // the standard plan and the hemisphere of lamp positions
  acquisition::PlanOptions plans;  // the calibration plans
  StorageOptions storage;
  RecoveryOptions recovery;
  ProcessingOptions processing;
  ApiOptions api;
  VerificationGate verification;

  template <typename V>
  void Fields(V& v) {
    v.Required("devices", devices);
    v("calibration", calibration);
    v("scan", scan);
    v("plans", plans);
    v("storage", storage);
    v("recovery", recovery);
    v("processing", processing);
    v("api", api);
    v("verification", verification);
  }
  Status Validate() const;
  // What the scan plans read.
  acquisition::PlanInputs plan_inputs() const { return {scan, plans}; }
};

Result<DaemonConfig> LoadDaemonConfig(const std::filesystem::path& path);

// The calibration a session is processed with: the configuration's, else the one the simulator
// wrote into the session; an error that says what to set when there is neither.
Result<RigCalibration> SessionCalibration(const DaemonConfig& config,
                                          const std::filesystem::path& session);

// The embedded default's file (etc/toile-sim.yaml where the sources or the install put it).
std::filesystem::path DefaultConfigPath();
// The dashboard's files: the installed ones, else the source tree's.
std::filesystem::path DefaultWebRoot();

}  // namespace toile::daemon
