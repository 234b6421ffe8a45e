// toiled as a service: sessions under a storage root, one scan at a time on a thread of its own
// (pause, resume, abort, resume an interrupted one), each complete scan processed as a job, the
// emergency stop, the frames, an event for every step and change of state, and the counters the
// metrics are made of. The control API (api.h) is a thin layer over it.
#pragma once

#include <atomic>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "toile/daemon/config.h"
#include "toile/daemon/events.h"
#include "toile/daemon/jobs.h"
#include "toile/daemon/operator.h"
#include "toile/daemon/session.h"

namespace toile::daemon {

// A session or job id as it may appear in a request: 1 to 64 of [A-Za-z0-9._-], starting with a
// letter or digit (so never "..", "/etc" or a hidden name): nothing outside the storage root can
// be named.
Status ValidateId(std::string_view id, std::string_view what);

struct ServiceCounters {
  std::atomic<uint64_t> frames{0};         // frames captured and recorded
  std::atomic<uint64_t> bytes{0};          // frame bytes written
  std::atomic<uint64_t> reconnects{0};     // devices reopened
  std::atomic<uint64_t> device_errors{0};  // sessions that failed on a device
  std::atomic<uint64_t> sessions{0};       // sessions run (each resume counted)
  std::atomic<uint64_t> steps{0};          // steps timed
  std::atomic<uint64_t> step_microseconds{0};
  std::atomic<uint64_t> estops{0};
};

class Service {
 public:
  // `storage`: the sessions' root (made if missing).
  Service(DaemonConfig config, std::filesystem::path config_file, std::filesystem::path storage);
  ~Service();  // aborts a running scan (its frame under way finished), cancels jobs, joins
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  EventBus& events() { return events_; }
  const ServiceCounters& counters() const { return counters_; }
  const std::filesystem::path& storage() const { return storage_; }

  // idle, scanning or paused; the session under way, its progress and the placement its plan
  // waits for; the jobs' count.
  nlohmann::json State() const;
  nlohmann::json Devices() const;

  // Starts `plan` into a new session `id` (a fresh one when empty); kBusy while a scan runs,
  // kInvalidArgument when the id exists.
  Result<std::string> StartScan(const std::string& plan, std::string id = {});
  // Continues an interrupted session (its own plan).
  Result<std::string> ResumeInterrupted(const std::string& id);
  Status Pause(const std::string& id);
  Status Resume(const std::string& id);
  Status Abort(const std::string& id);
  // The operator has placed the target that session `id`'s plan asked for (placement `index` of
  // `kind`, as the `operator` event and the status say): the plan goes on.
  Status Continue(const std::string& id, std::string_view kind, int index);
  // Stops the rig whatever else goes on: the scan told to stop, device retries given up, each
  // device stopped on its own (the session's, or when idle the configuration's, opened for it).
  // Holds no lock that the status, the watchdog or a starting scan waits on.
  EmergencyStopReport EmergencyStop();
  // Pauses or resumes whatever session scans (SIGUSR1, SIGUSR2); false when none does.
  bool PauseCurrent();
  bool ResumeCurrent();
  // Waits for the scan under way to end (tests, shutdown).
  void WaitForScan();
  // Idle, paused, or a frame recorded within `stall` (what feeds systemd's watchdog).
  bool Healthy(std::chrono::milliseconds stall) const;
  // The longest a healthy scan goes without a frame: a capture and a move timing out, and the
  // device waited for and reopened as often as recovery allows, with 10 s to spare.
  std::chrono::milliseconds StallLimit() const;
  // One line for systemd's STATUS=: "idle", "scanning ID: 12/61 geometry/p003/e0", "paused ID".
  std::string Describe() const;

  Result<nlohmann::json> Sessions() const;
  Result<nlohmann::json> Session(const std::string& id) const;
  Result<std::filesystem::path> FramePath(const std::string& id, uint64_t seq) const;

  Result<uint64_t> Process(const std::string& id);
  nlohmann::json Jobs() const;
  JobPool& jobs() { return *jobs_; }

 private:
  Result<std::string> Launch(std::string plan, std::string id, bool resume);
  void Run(const std::string& plan, std::string id, bool resume, std::stop_token stop);
  Status CheckCurrent(const std::string& id) const;

  DaemonConfig config_;
  std::filesystem::path config_file_, storage_;
  EventBus events_;
  ServiceCounters counters_;
  std::unique_ptr<JobPool> jobs_;
  PauseGate pause_;
  ApiOperator operator_;  // moves the targets of a plan on a rig that is not simulated

  mutable std::mutex mutex_;
  std::string current_;  // the session scanning, empty when idle
  nlohmann::json progress_ = nlohmann::json::object();
  std::chrono::steady_clock::time_point last_progress_;
  std::jthread scan_;
  std::map<std::string, std::shared_ptr<std::mutex>> processing_locks_;  // one per session
  // The scan's devices while they are open. Its own lock: the emergency stop holds it over
  // device I/O (so the devices outlive the stop), and nothing else waits on it.
  std::mutex devices_mutex_;
  RigDevices* devices_ = nullptr;
};

}  // namespace toile::daemon
