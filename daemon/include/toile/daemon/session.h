// One scan session of toiled: the devices opened from the configuration through the registry
// (each wrapped so that it is waited for and reopened when it goes away), the free space checked
// against the scan's estimate, the geometry and reflectance plan run into a recording, and the
// stop document written: success, abort (stopped by the operator or SIGTERM: the frame under way
// is finished first) or fail. A full disk leaves the session without a stop document, so that
// it can be resumed once space is made; so does a crash. Resuming continues after the last
// complete event, and the resumed session holds the same steps as an uninterrupted one.
#pragma once

#include <filesystem>
#include <functional>
#include <stop_token>

#include "toile/core/recording.h"
#include "toile/daemon/config.h"
#include "toile/drivers/projector.h"
#include "toile/sim/scan.h"

namespace toile::daemon {

// The geometry scan's structured-light sequence for a projector of `width` x `height`, and its
// descriptor (stored with the geometry stream).
struct GeometryPatterns {
  drivers::PatternSequence sequence;
  nlohmann::json descriptor;
};
Result<GeometryPatterns> MakeGeometryPatterns(const sim::ScanOptions& scan, int width, int height);

struct SessionOptions {
  std::filesystem::path directory;
  bool resume = false;                // continue the interrupted session in `directory`
  std::filesystem::path config_file;  // recorded in the start document
};

struct SessionReport {
  ExitStatus exit = ExitStatus::kSuccess;
  bool stopped = true;      // false: left without a stop document (full disk), resumable
  size_t events = 0;        // in the recording, all sessions of it together
  uint64_t reconnects = 0;  // devices reopened during this run
  std::string reason;
};

// Estimated bytes of a scan's frames (uncompressed: an upper bound of what is written).
uint64_t EstimateScanBytes(const sim::ScanOptions& scan, int patterns,
                           const drivers::CameraCapabilities& camera, drivers::PixelFormat format);

// Stops everything at once: the arm (halted, lamp off, further moves refused until cleared) and
// the projector (black), in parallel; each device is tried even when another fails, and the error
// names every one that failed.
Status EmergencyStopAll(const sim::ScanDevices& devices);

Result<SessionReport> RunSession(
    const DaemonConfig& config, const SessionOptions& options, std::stop_token stop = {},
    const std::function<void(const sim::ScanProgress&)>& progress = {});

}  // namespace toile::daemon
