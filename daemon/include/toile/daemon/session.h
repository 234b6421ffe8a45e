// One scan session of toiled: the devices opened from the configuration through the registry
// (each wrapped so that it is waited for and reopened when it goes away), the free space checked
// against the scan's estimate, the geometry and reflectance plan run into a recording, and the
// stop document written: success, abort (stopped by the operator or SIGTERM: the frame under way
// is finished first) or fail. A full disk leaves the session without a stop document, so that
// it can be resumed once space is made; so does a crash. Resuming continues after the last
// complete event, and the resumed session holds the same steps as an uninterrupted one.
#pragma once

#include <condition_variable>
#include <filesystem>
#include <functional>
#include <mutex>
#include <stop_token>

#include "toile/acquisition/plan.h"
#include "toile/core/recording.h"
#include "toile/daemon/config.h"
#include "toile/daemon/operator.h"
#include "toile/daemon/reconnecting.h"
#include "toile/drivers/projector.h"
#include "toile/drivers/registry.h"
#include "toile/sim/world.h"

namespace toile::daemon {

// Holds a running session between two frames (the frame under way is finished first, the
// journal stays whole) until it is resumed or stopped.
class PauseGate {
 public:
  void Pause();
  void Resume();
  bool paused() const;
  // Returns at once when not paused; else when resumed or when `stop` is requested.
  void WaitWhilePaused(std::stop_token stop);

 private:
  mutable std::mutex mutex_;
  std::condition_variable_any changed_;
  bool paused_ = false;
};

// The rig's devices opened from the configuration through the registry (every driver: sim,
// hardware, replay), each wrapped so that it is waited for and reopened when it goes away.
struct RigDevices {
  std::shared_ptr<sim::SimWorldPool> worlds;
  std::shared_ptr<Recovery> recovery;
  std::unique_ptr<ReconnectingCamera> camera;
  std::unique_ptr<ReconnectingProjector> projector;
  std::unique_ptr<ReconnectingLightArm> arm;
  // The simulated rig's world where the camera is simulated; null for other drivers.
  std::shared_ptr<sim::SimWorld> world;

  // `worlds`: simulated worlds made elsewhere (toile demo's, shared with its protocol peers);
  // null: a pool of its own.
  static Result<std::unique_ptr<RigDevices>> Open(
      const DaemonConfig& config, std::shared_ptr<sim::SimWorldPool> worlds = nullptr);
  acquisition::ScanDevices devices() const { return {*camera, *projector, *arm}; }
};

struct SessionOptions {
  std::filesystem::path directory;
  bool resume = false;                // continue the interrupted session in `directory`
  std::filesystem::path config_file;  // recorded in the start document
  std::string plan = "standard";      // a registered plan; a resumed session keeps its own
  // Asked to move the targets of a calibration plan; a simulated rig places its own. Null: a
  // calibration plan on real devices is refused.
  acquisition::Operator* person = nullptr;
  PauseGate* pause = nullptr;  // may be null
  // Called with the session's devices once they are open, and with null before they close (the
  // emergency stop reaches them through it); may be empty.
  std::function<void(RigDevices*)> on_devices = {};
  std::shared_ptr<sim::SimWorldPool> worlds = nullptr;  // see RigDevices::Open
};

struct SessionReport {
  std::string plan;  // the one run (a resumed session's own)
  ExitStatus exit = ExitStatus::kSuccess;
  bool stopped = true;      // false: left without a stop document (full disk), resumable
  size_t events = 0;        // in the recording, all sessions of it together
  uint64_t reconnects = 0;  // devices reopened during this run
  std::string reason;
};

// Estimated bytes of `frames` frames (uncompressed: an upper bound of what is written).
uint64_t EstimateScanBytes(int frames, const drivers::CameraCapabilities& camera,
                           drivers::PixelFormat format);

// What the emergency stop did to each device it reached.
struct DeviceStop {
  std::string device;  // "arm", "projector"
  bool ok = false;
  std::string did;  // "halted at (30.0, 45.0) deg, lamp off", or why it could not be stopped
};
struct EmergencyStopReport {
  std::vector<DeviceStop> devices;
  bool scan_aborted = false;  // a scan was running and is told to stop
  bool ok() const;
  nlohmann::json ToJson() const;
  // "arm: halted ..., lamp off; projector: black" for the log.
  std::string Describe() const;
};

// Stops everything at once, each device on its own thread so that none waits for another: the
// arm (halted, further moves refused until cleared, then its lamp turned off by its own command,
// not left to the firmware) and the projector (black). Each device is tried even when another
// fails; the report says what each one did.
EmergencyStopReport EmergencyStopAll(const acquisition::ScanDevices& devices);
// The same with no session open: the projector and the arm of `config` each opened on its own
// (one that cannot be opened is reported, and does not keep the other from being stopped).
EmergencyStopReport EmergencyStopConfigured(const DaemonConfig& config);

// Every device section read and validated by its driver, opening nothing (toiled --check-config);
// the first error names the file, line and key. On success, the driver of each device.
struct DeviceDrivers {
  std::string camera, projector, arm;
};
Result<DeviceDrivers> CheckDevices(const DaemonConfig& config);

Result<SessionReport> RunSession(
    const DaemonConfig& config, const SessionOptions& options, std::stop_token stop = {},
    const std::function<void(const acquisition::ScanProgress&)>& progress = {});

}  // namespace toile::daemon
