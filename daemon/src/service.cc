#include "toile/daemon/service.h"

#include <fmt/chrono.h>

#include <ctime>

#include "toile/core/log.h"
#include "toile/core/recording.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Status ValidateId(std::string_view id, std::string_view what) {
  const auto allowed = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
  };
  if (id.empty() || id.size() > 64 || !std::isalnum(static_cast<unsigned char>(id[0])) ||
      !std::all_of(id.begin(), id.end(), allowed)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{} '{}': an id is 1 to 64 of A-Z a-z 0-9 . _ - and starts with a letter or "
                     "a digit",
                     what, id);
  }
  return Ok();
}

namespace {

nlohmann::json JobJson(const JobInfo& j) {
  nlohmann::json out{{"id", j.id},
                     {"name", j.name},
                     {"state", EnumToString(j.state)},
                     {"stage", j.stage},
                     {"stage_index", j.stage_index},
                     {"stages", j.stages},
                     {"done", j.done},
                     {"total", j.total},
                     {"seconds", j.seconds}};
  if (!j.error.empty()) out["error"] = j.error;
  return out;
}

std::string NewSessionId(std::string_view plan, const fs::path& storage) {
  const std::string base =
      fmt::format("{:%Y%m%d-%H%M%S}-{}", fmt::gmtime(std::time(nullptr)), plan);
  std::string id = base;
  for (int n = 2; fs::exists(storage / id); ++n) id = fmt::format("{}-{}", base, n);
  return id;
}

// A complete session of `plan` is processed into a digital copy.
bool MakesACopy(const std::string& plan) {
  auto found = acquisition::FindPlan(plan);
  return found && (*found)->makes_a_copy();
}

uint64_t FrameBytes(const Recording& recording, size_t from_event) {
  uint64_t bytes = 0;
  for (size_t i = from_event; i < recording.events.size(); ++i) {
    const EventDoc& e = recording.events[i];
    std::error_code ec;
    if (!e.frame.empty()) bytes += fs::file_size(recording.FramePath(e), ec);
  }
  return bytes;
}

// RunSession with a last resort: whatever it throws ends the session as fail (its recording
// stopped when it has one) with the rig stopped, and the daemon goes on.
Result<SessionReport> GuardedSession(
    const DaemonConfig& config, const SessionOptions& options, std::stop_token stop,
    const std::function<void(const acquisition::ScanProgress&)>& progress) {
  std::string what;
  try {
    return RunSession(config, options, stop, progress);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
    what = "an unknown exception";
  }
  Logger("daemon.service")
      ->critical("session {}: the scan failed with {}; stopping the rig",
                 options.directory.filename().string(), what);
  const EmergencyStopReport stopped = EmergencyStopConfigured(config);
  if (auto writer = RecordingWriter::Resume(options.directory))
    (void)writer->Stop(ExitStatus::kFail, "an internal error: " + what);
  return MakeError(ErrorCode::kInternal, "the scan failed with an internal error ({}); {}", what,
                   stopped.ok() ? "the rig is stopped" : stopped.Describe());
}

}  // namespace

Service::Service(DaemonConfig config, fs::path config_file, fs::path storage)
    : config_(std::move(config)),
      config_file_(std::move(config_file)),
      storage_(std::move(storage)),
      operator_([this](const nlohmann::json& placement) {
        nlohmann::json event = placement;
        {
          std::lock_guard lock(mutex_);
          event["session"] = current_;
        }
        events_.Publish("operator", event);
      }) {
  std::error_code ec;
  fs::create_directories(storage_, ec);
  jobs_ = std::make_unique<JobPool>(config_.processing.jobs, [this](const JobInfo& info) {
    events_.Publish("job", JobJson(info));
  });
}

Service::~Service() {
  scan_.request_stop();
  pause_.Resume();
  if (scan_.joinable()) scan_.join();
  jobs_.reset();
  events_.Close();
}

nlohmann::json Service::State() const {
  std::lock_guard lock(mutex_);
  size_t active = 0, finished = 0;
  for (const JobInfo& job : jobs_->List())
    (job.state == JobState::kQueued || job.state == JobState::kRunning ? active : finished) += 1;
  nlohmann::json out{{"state", current_.empty()  ? "idle"
                               : pause_.paused() ? "paused"
                                                 : "scanning"},
                     {"storage", storage_.string()},
                     {"config", config_file_.string()},
                     {"jobs", active},
                     {"jobs_finished", finished},
                     {"last_event", events_.last()}};
  if (!current_.empty()) {
    out["session"] = current_;
    out["progress"] = progress_;
    if (nlohmann::json waiting = operator_.Waiting(); !waiting.is_null())
      out["operator"] = std::move(waiting);
  }
  return out;
}

nlohmann::json Service::Devices() const {
  nlohmann::json out;
  for (const auto& [name, section] : {std::pair{"camera", &config_.devices.camera},
                                      std::pair{"projector", &config_.devices.projector},
                                      std::pair{"arm", &config_.devices.arm}}) {
    out[name] = {{"driver", section->Child("driver").yaml().as<std::string>("")},
                 {"section", YAML::Dump(section->yaml())}};
  }
  return out;
}

Result<std::string> Service::StartScan(const std::string& plan, std::string id) {
  TOILE_RETURN_IF_ERROR(acquisition::FindPlan(plan));
  if (id.empty()) {
    id = NewSessionId(plan, storage_);
  } else {
    TOILE_RETURN_IF_ERROR(ValidateId(id, "session"));
    if (fs::exists(storage_ / id))
      return MakeError(ErrorCode::kInvalidArgument,
                       "session '{}' exists: pick another id, or resume it if it was interrupted",
                       id);
  }
  return Launch(plan, std::move(id), false);
}

Result<std::string> Service::ResumeInterrupted(const std::string& id) {
  TOILE_ASSIGN_OR_RETURN(nlohmann::json session, Session(id));
  if (session["state"] != "interrupted")
    return MakeError(ErrorCode::kInvalidArgument, "session '{}' is {}, not interrupted", id,
                     session["state"].get<std::string>());
  return Launch(session.value("plan", ""), id, true);  // the session keeps its recorded plan
}

Result<std::string> Service::Launch(std::string plan, std::string id, bool resume) {
  std::lock_guard lock(mutex_);
  if (!current_.empty())
    return MakeError(ErrorCode::kBusy, "session '{}' is scanning: wait for it, or abort it",
                     current_);
  if (scan_.joinable()) scan_.join();  // the last one has ended
  current_ = id;
  progress_ = nlohmann::json::object();
  last_progress_ = std::chrono::steady_clock::now();
  pause_.Resume();
  scan_ = std::jthread([this, plan = std::move(plan), id, resume](std::stop_token stop) {
    Run(plan, id, resume, stop);
  });
  return id;
}

void Service::Run(const std::string& plan, std::string id, bool resume, std::stop_token stop) {
  auto log = Logger("daemon.service");
  events_.Publish("session", {{"session", id}, {"state", "scanning"}, {"plan", plan}});
  SessionOptions options{storage_ / id, resume, config_file_, plan, &operator_, &pause_};
  options.on_devices = [this](RigDevices* devices) {
    std::lock_guard lock(devices_mutex_);
    devices_ = devices;
  };
  size_t events_before = 0;
  if (resume) {
    if (auto before = ReadRecording(storage_ / id)) events_before = before->events.size();
  }
  auto last = std::chrono::steady_clock::now();
  ++counters_.sessions;
  auto report = GuardedSession(config_, options, stop, [&](const acquisition::ScanProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    ++counters_.frames;
    ++counters_.steps;
    counters_.step_microseconds +=
        std::chrono::duration_cast<std::chrono::microseconds>(now - last).count();
    last = now;
    const nlohmann::json step{
        {"session", id}, {"done", p.done}, {"total", p.total}, {"step", p.step_id}};
    {
      std::lock_guard lock(mutex_);
      progress_ = step;
      last_progress_ = now;
    }
    events_.Publish("step", step);
  });
  nlohmann::json ended{{"session", id}};
  if (!report) {
    ended["state"] = "failed";
    ended["reason"] = report.error().message();
    if (report.error().code() == ErrorCode::kDevice ||
        report.error().code() == ErrorCode::kDisconnected)
      ++counters_.device_errors;
    log->error("session {}: {}", id, report.error().message());
  } else {
    counters_.reconnects += report->reconnects;
    ended["state"] =
        !report->stopped ? "paused-disk-full" : std::string(EnumToString(report->exit));
    ended["events"] = report->events;
    if (!report->reason.empty()) ended["reason"] = report->reason;
    if (report->exit == ExitStatus::kFail && report->stopped) ++counters_.device_errors;
  }
  if (auto recording = ReadRecording(storage_ / id))
    counters_.bytes += FrameBytes(*recording, events_before);
  {
    std::lock_guard lock(mutex_);
    current_.clear();
  }
  events_.Publish("session", ended);
  if (report && report->stopped && report->exit == ExitStatus::kSuccess &&
      config_.processing.after_scan && MakesACopy(report->plan)) {
    if (auto job = Process(id); !job) log->error("session {}: {}", id, job.error().message());
  }
}

Status Service::CheckCurrent(const std::string& id) const {
  TOILE_RETURN_IF_ERROR(ValidateId(id, "session"));
  std::lock_guard lock(mutex_);
  if (current_ != id) {
    if (!fs::exists(storage_ / id)) return MakeError(ErrorCode::kNotFound, "no session '{}'", id);
    return MakeError(ErrorCode::kInvalidArgument, "session '{}' is not scanning", id);
  }
  return Ok();
}

Status Service::Continue(const std::string& id, std::string_view kind, int index) {
  TOILE_RETURN_IF_ERROR(CheckCurrent(id));
  return operator_.Continue(kind, index);
}

Status Service::Pause(const std::string& id) {
  TOILE_RETURN_IF_ERROR(CheckCurrent(id));
  pause_.Pause();
  events_.Publish("session", {{"session", id}, {"state", "paused"}});
  return Ok();
}

Status Service::Resume(const std::string& id) {
  TOILE_RETURN_IF_ERROR(CheckCurrent(id));
  pause_.Resume();
  events_.Publish("session", {{"session", id}, {"state", "scanning"}});
  return Ok();
}

Status Service::Abort(const std::string& id) {
  TOILE_RETURN_IF_ERROR(CheckCurrent(id));
  std::lock_guard lock(mutex_);
  scan_.request_stop();
  return Ok();
}

EmergencyStopReport Service::EmergencyStop() {
  ++counters_.estops;
  EmergencyStopReport report;
  {
    std::unique_lock devices(devices_mutex_);
    if (devices_) {
      devices_->recovery->Preempt();
      {
        std::lock_guard lock(mutex_);  // never held over device I/O
        scan_.request_stop();
      }
      report = EmergencyStopAll(devices_->devices());
      report.scan_aborted = true;
    } else {
      devices.unlock();
      // No scan: the devices are opened to be stopped (a lamp left on, an arm moved by hand).
      report = EmergencyStopConfigured(config_);
    }
  }
  nlohmann::json event = report.ToJson();
  event["ok"] = report.ok();
  if (!report.ok()) event["reason"] = report.Describe();
  events_.Publish("estop", event);
  return report;
}

bool Service::PauseCurrent() {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = current_;
  }
  return !id.empty() && Pause(id);
}

bool Service::ResumeCurrent() {
  std::string id;
  {
    std::lock_guard lock(mutex_);
    id = current_;
  }
  return !id.empty() && Resume(id);
}

void Service::WaitForScan() {
  std::jthread scan;
  {
    std::lock_guard lock(mutex_);
    scan = std::move(scan_);
  }
  if (scan.joinable()) scan.join();
}

bool Service::Healthy(std::chrono::milliseconds stall) const {
  std::lock_guard lock(mutex_);
  return current_.empty() || pause_.paused() ||
         std::chrono::steady_clock::now() - last_progress_ < stall;
}

std::chrono::milliseconds Service::StallLimit() const {
  double step_ms = 0;
  for (const acquisition::ScanPlan* plan : acquisition::Plans()) {
    const auto& settings = plan->Settings(config_.plan_inputs());
    step_ms = std::max(step_ms, settings.capture_timeout_ms + settings.move_timeout_ms);
  }
  const double recovery_ms =
      config_.recovery.reconnect_timeout_ms * (config_.recovery.reconnects_per_call + 1);
  return std::chrono::milliseconds(static_cast<int64_t>(step_ms + recovery_ms + 10000));
}

std::string Service::Describe() const {
  std::lock_guard lock(mutex_);
  if (current_.empty()) return "idle";
  if (pause_.paused()) return "paused " + current_;
  return fmt::format("scanning {}: {}/{} {}", current_, progress_.value("done", 0),
                     progress_.value("total", 0), progress_.value("step", ""));
}

Result<nlohmann::json> Service::Session(const std::string& id) const {
  TOILE_RETURN_IF_ERROR(ValidateId(id, "session"));
  const fs::path dir = storage_ / id;
  if (!fs::exists(dir / kJournalFileName))
    return MakeError(ErrorCode::kNotFound, "no session '{}' in {}", id, storage_.string());
  TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(dir));
  std::string state;
  {
    std::lock_guard lock(mutex_);
    if (current_ == id) state = pause_.paused() ? "paused" : "scanning";
  }
  if (state.empty())
    state = recording.stop ? std::string(EnumToString(recording.stop->exit_status)) : "interrupted";
  nlohmann::json out{{"id", id},
                     {"state", state},
                     {"plan", recording.start.plan},
                     {"events", recording.events.size()},
                     {"started", recording.start.time},
                     {"resumes", recording.resumes.size()}};
  if (recording.stop && !recording.stop->reason.empty()) out["reason"] = recording.stop->reason;
  const SessionProducts products = SessionProducts::Of(dir);
  if (fs::exists(products.report)) {
    auto text = ReadFileText(products.report);
    const nlohmann::json report = text ? nlohmann::json::parse(*text, nullptr, false)
                                       : nlohmann::json(nlohmann::json::value_t::discarded);
    if (!report.is_discarded())
      out["products"] = report;
    else
      out["products_error"] = "products.json is unreadable or not JSON: process the session again";
  }
  return out;
}

Result<nlohmann::json> Service::Sessions() const {
  nlohmann::json out = nlohmann::json::array();
  std::error_code ec;
  std::vector<std::string> ids;
  for (const auto& entry : fs::directory_iterator(storage_, ec))
    if (entry.is_directory() && fs::exists(entry.path() / kJournalFileName))
      ids.push_back(entry.path().filename().string());
  if (ec) return MakeError(ErrorCode::kIo, "cannot list {}: {}", storage_.string(), ec.message());
  std::sort(ids.begin(), ids.end());
  for (const std::string& id : ids) {
    if (!ValidateId(id, "session")) continue;  // not made by the service
    auto session = Session(id);
    out.push_back(session ? *session
                          : nlohmann::json{{"id", id},
                                           {"state", "unreadable"},
                                           {"reason", session.error().message()}});
  }
  return out;
}

Result<fs::path> Service::FramePath(const std::string& id, uint64_t seq) const {
  TOILE_RETURN_IF_ERROR(ValidateId(id, "session"));
  TOILE_ASSIGN_OR_RETURN(Recording recording, ReadRecording(storage_ / id));
  for (const EventDoc& e : recording.events)
    if (e.seq_num == seq && !e.frame.empty()) return recording.FramePath(e);
  return MakeError(ErrorCode::kNotFound, "session '{}' has no frame of event {}", id, seq);
}

Result<uint64_t> Service::Process(const std::string& id) {
  TOILE_RETURN_IF_ERROR(ValidateId(id, "session"));
  const fs::path dir = storage_ / id;
  if (!fs::exists(dir / kJournalFileName))
    return MakeError(ErrorCode::kNotFound, "no session '{}'", id);
  TOILE_ASSIGN_OR_RETURN(RigCalibration calibration, SessionCalibration(config_, dir));
  std::shared_ptr<std::mutex> session_lock;
  {
    std::lock_guard lock(mutex_);
    auto& held = processing_locks_[id];
    if (!held) held = std::make_shared<std::mutex>();
    session_lock = held;
  }
  // Two jobs on one session take turns: each writes the same products.
  return jobs_->Submit(
      "process " + id, [this, dir, calibration, session_lock](JobContext& context) -> Status {
        std::lock_guard turn(*session_lock);
        TOILE_ASSIGN_OR_RETURN(ProcessingReport report,
                               ProcessSession(dir, calibration, config_.processing, context));
        return Ok();
      });
}

nlohmann::json Service::Jobs() const {
  nlohmann::json out = nlohmann::json::array();
  for (const JobInfo& j : jobs_->List()) out.push_back(JobJson(j));
  return out;
}

}  // namespace toile::daemon
