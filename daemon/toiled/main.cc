// toiled: runs a scan session on the rig its configuration describes (the simulated rig by
// default), recording every frame, then processes it into a digital copy on a worker pool;
// resumes an interrupted session; SIGTERM or SIGINT finishes the frame under way, writes the stop
// document (abort) and exits 0 (during processing: cancels it, the session is kept).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include "toile/acquisition/plan.h"
#include "toile/core/error.h"
#include "toile/core/log.h"
#include "toile/core/signals.h"
#include "toile/daemon/api.h"
#include "toile/daemon/notify.h"
#include "toile/daemon/processing.h"
#include "toile/daemon/session.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toiled: error: %s\n", message.c_str());
  return 1;
}

// The session's processing as a job on the pool, its stages logged; a stop cancels it.
int Process(const toile::daemon::DaemonConfig& config, const std::string& session,
            std::stop_token stop) {
  namespace daemon = toile::daemon;
  auto log = toile::Logger("toiled");
  auto calibration = daemon::SessionCalibration(config, session);
  if (!calibration) return Fail(calibration.error().message());
  std::string last_stage;
  auto ended = daemon::ProcessSessionAndWait(
      session, *calibration, config.processing, stop, [&](const daemon::JobInfo& info) {
        if (info.state == daemon::JobState::kRunning && info.stage != last_stage) {
          log->info("processing {}: stage {}/{} {}", session, info.stage_index, info.stages,
                    info.stage);
          last_stage = info.stage;
        }
      });
  if (!ended) return Fail(ended.error().message());
  if (ended->job.state == daemon::JobState::kCancelled) {
    log->warn(
        "processing {} cancelled; the recording is whole: run toiled --process-only to "
        "process it",
        session);
    return 0;
  }
  if (!ended->report) return Fail(ended->job.error);
  const daemon::ProcessingReport* report = &*ended->report;
  log->info("processed {} in {:.1f} s: {} -> {}", session, ended->job.seconds,
            report->copy ? fmt::format("a digital copy of {} x {} texels, {} boxes, {} bytes",
                                       report->copy->width, report->copy->height,
                                       report->copy->boxes, report->copy->written.total_bytes)
                         : std::string("no reflectance stream, no digital copy"),
            daemon::SessionProducts::Of(session).root.string());
  return 0;
}

// The service: the control API on the sessions under `storage` until SIGTERM or SIGINT.
// `signalled`: where the signal thread finds the service for SIGUSR1 and SIGUSR2.
int Serve(const toile::daemon::DaemonConfig& config, const std::string& config_file,
          const std::filesystem::path& storage, std::stop_token stop,
          std::atomic<toile::daemon::Service*>& signalled) {
  namespace daemon = toile::daemon;
  daemon::Service service(config, config_file, storage);
  signalled = &service;
  struct Unset {
    std::atomic<daemon::Service*>& service;
    ~Unset() { service = nullptr; }
  } unset{signalled};
  const std::filesystem::path token_file = config.api.token_file.empty()
                                               ? storage / "api-token"
                                               : std::filesystem::path(config.api.token_file);
  auto token = daemon::LoadOrCreateToken(token_file);
  if (!token) return Fail(token.error().message());
  auto api = daemon::ApiServer::Start(service, config.api, *token);
  if (!api) return Fail(api.error().message());
  auto log = toile::Logger("toiled");
  // systemd: ready once the API listens; the watchdog fed only while the daemon makes progress
  // (idle, paused, or a frame within the stall limit), so a scan stuck in a driver is restarted.
  const auto notifier = daemon::SystemdNotifier::FromEnvironment();
  const std::string listening = fmt::format("API on {}:{}", config.api.host, (*api)->port());
  if (auto ok = notifier.Send("READY=1\nSTATUS=" + listening); !ok)
    log->warn("{}", ok.error().message());
  const auto beat =
      notifier.watchdog()
          ? std::chrono::duration_cast<std::chrono::milliseconds>(*notifier.watchdog() / 2)
          : std::chrono::milliseconds(1000);
  const auto stall = service.StallLimit();
  std::mutex mutex;
  std::condition_variable_any stopped;
  std::unique_lock lock(mutex);
  bool fed = true;
  while (!stopped.wait_for(lock, stop, beat, [] { return false; }) && !stop.stop_requested()) {
    const bool healthy = service.Healthy(stall);
    if (!healthy && fed)
      log->error("no frame for {} s while scanning: systemd's watchdog is no longer fed",
                 stall.count() / 1000);
    fed = healthy;
    std::string state = fmt::format("STATUS={}; {}", listening, service.Describe());
    if (healthy && notifier.watchdog()) state.insert(0, "WATCHDOG=1\n");
    (void)notifier.Send(state);
  }
  (void)notifier.Send("STOPPING=1\nSTATUS=stopping");
  log->info("stopping: the scan under way finishes its frame and aborts");
  (*api)->Stop();
  return 0;
}

}  // namespace

// --check-config: the configuration as loaded (read and validated), its devices checked by their
// drivers, none opened.
int CheckConfig(const toile::daemon::DaemonConfig& config, const std::string& file) {
  auto drivers = toile::daemon::CheckDevices(config);
  if (!drivers) return Fail(drivers.error().message());
  fmt::print("{}: valid (camera '{}', projector '{}', light arm '{}'; no device was opened)\n",
             file, drivers->camera, drivers->projector, drivers->arm);
  return 0;
}

namespace {

struct Args {
  std::string config_file = toile::daemon::DefaultConfigPath().string(), session, log_level,
              plan_name = "standard", storage;
  bool resume = false, no_process = false, process_only = false, check_config = false;
  std::optional<int> port;
};

std::string Footer() {
  return "Examples:\n"
         "  toiled --session sessions/one                          the simulated rig "
         "(etc/toile-sim.yaml)\n"
         "  toiled --storage /var/lib/toile                        serve the control API "
         "(docs/api.md)\n"
         "  toiled --config etc/rig.example.yaml --check-config    validate a real rig's file, "
         "opening nothing\n"
         "  toiled --config rig.yaml --session sessions/two        a real rig (docs/devices.md)\n"
         "  toiled --config rig.yaml --session sessions/two --resume   continue after a crash\n"
         "  toiled --config rig.yaml --session sessions/two --process-only   process it again\n"
         "  toiled --config rig.yaml --session sessions/cal --plan calibration   the board, pose "
         "by "
         "pose\n"
         "Plans (--plan):\n" +
         toile::acquisition::PlansHelp() +
         "An [operator] plan prompts on this terminal for each placement of its targets.\n"
         "The session is processed once its scan is complete (decode, heightfield, reflectance "
         "fit,\n"
         "digital copy) into SESSION/products/, unless --no-process or processing.after_scan: "
         "false.\n"
         "SIGTERM or Ctrl-C stops after the frame under way; the session ends with exit status "
         "'abort'.\n"
         "SIGUSR1 pauses the scan after the frame under way, SIGUSR2 resumes it.\n"
         "Exit status: 0 done or stopped, 1 failed (the scan or its processing), 2 paused on a "
         "full "
         "disk (resume it once space is made).";
}

void AddOptions(CLI::App& app, Args& a) {
  app.add_option("--config", a.config_file, "rig configuration (YAML)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  auto* session_option =
      app.add_option("--session", a.session, "run one session into this directory (a recording)");
  app.add_option("--storage", a.storage,
                 "serve the control API on the sessions under this directory (storage.root)")
      ->excludes(session_option);
  app.add_option("--port", a.port, "the API's port (api.port; 0: any free port)");
  app.add_flag("--resume", a.resume, "continue the interrupted session in --session");
  app.add_option("--plan", a.plan_name, toile::acquisition::PlanChoices())->capture_default_str();
  app.add_flag("--no-process", a.no_process, "record the session only");
  app.add_flag("--process-only", a.process_only,
               "process the recorded session in --session (no device is opened)")
      ->excludes("--resume")
      ->excludes("--no-process");
  app.add_option("--log-level", a.log_level,
                 "log levels, e.g. 'info' or 'warn,daemon=debug,drivers.aravis=trace'");
  app.add_flag("--check-config", a.check_config,
               "read and validate --config (every section, each device's by its driver) and "
               "exit, opening no device");
}

// SIGUSR1 and SIGUSR2 pause and resume the scan (the service's, under --storage); SIGINT and
// SIGTERM are logged here and ask the session to stop through the watch's stop token.
std::function<void(int)> OnSignal(toile::daemon::PauseGate& pause,
                                  std::atomic<toile::daemon::Service*>& service) {
  return [&pause, &service](int signal) {
    toile::daemon::Service* serving = service;
    auto log = toile::Logger("toiled");
    if (signal == SIGUSR1) {
      log->warn("SIGUSR1: pausing after the frame under way");
      if (!serving)
        pause.Pause();
      else if (!serving->PauseCurrent())
        log->warn("SIGUSR1: no scan to pause");
    } else if (signal == SIGUSR2) {
      if (!serving)
        pause.Resume();
      else if (!serving->ResumeCurrent())
        log->warn("SIGUSR2: no scan to resume");
    } else {
      log->warn("signal {}: stopping after the frame under way", signal);
    }
  };
}

// No --session: the control API on --storage (or storage.root) until a signal.
int ServeStorage(toile::daemon::DaemonConfig& config, const Args& a, std::stop_token stop,
                 std::atomic<toile::daemon::Service*>& service) {
  const std::string storage = a.storage.empty() ? config.storage.root : a.storage;
  if (storage.empty())
    return Fail(
        "give --session DIR to run one session, or --storage DIR (storage.root) to serve "
        "the control API");
  if (a.resume || a.process_only)
    return Fail(
        "--resume and --process-only go with --session; through the API: POST "
        "/api/v1/sessions/ID/resume-interrupted or /process");
  if (a.port) config.api.port = *a.port;
  return Serve(config, a.config_file, storage, stop, service);
}

// --session: its scan, then its processing unless it is not wanted or the plan makes no copy.
int RunOneSession(const toile::daemon::DaemonConfig& config, const Args& a, std::stop_token stop,
                  toile::daemon::PauseGate& pause) {
  auto log = toile::Logger("toiled");
  int last_percent = -1;
  toile::daemon::TerminalOperator person(STDIN_FILENO, stderr);
  auto report = toile::daemon::RunSession(
      config, {a.session, a.resume, a.config_file, a.plan_name, &person, &pause}, stop,
      [&](const toile::acquisition::ScanProgress& p) {
        const int percent = p.total ? 100 * p.done / p.total : 100;
        if (percent / 10 != last_percent / 10)
          log->info("{}/{} frames ({}%) {}", p.done, p.total, percent, p.step_id);
        last_percent = percent;
      });
  if (!report) return Fail(report.error().message());
  if (!report->stopped) {
    log->error("session {} paused after {} events: {}; free space, then run it again with --resume",
               a.session, report->events, report->reason);
    return 2;
  }
  log->info("session {}: {} events, {} reconnects, exit status {}{}", a.session, report->events,
            report->reconnects, toile::EnumToString(report->exit),
            report->reason.empty() ? "" : ": " + report->reason);
  if (report->exit == toile::ExitStatus::kFail) return 1;
  if (report->exit == toile::ExitStatus::kAbort || a.no_process || !config.processing.after_scan)
    return 0;
  const toile::acquisition::ScanPlan* ran = *toile::acquisition::FindPlan(report->plan);
  if (!ran->makes_a_copy()) {
    if (const std::string next = ran->NextStep(a.session); !next.empty())
      log->info("a {} session: {}", ran->name(), next);
    return 0;
  }
  return Process(config, a.session, stop);
}

}  // namespace

// Anything thrown past the commands (out of memory, a library's exception) ends the program
// with its message, not std::terminate.
int main(int argc, char** argv) try {
  CLI::App app{
      "toiled: the Toile rig daemon. Runs a scan session into a recording and processes it, or "
      "serves the control API (--storage)."};
  app.footer(Footer());
  Args a;
  AddOptions(app, a);
  CLI11_PARSE(app, argc, argv);
  if (!a.log_level.empty()) {
    if (auto ok = toile::SetLogLevels(a.log_level); !ok) return Fail(ok.error().message());
  }
  auto config = toile::daemon::LoadDaemonConfig(a.config_file);
  if (!config) return Fail(config.error().message());
  if (a.check_config) return CheckConfig(*config, a.config_file);
  if (auto plan = toile::acquisition::FindPlan(a.plan_name); !plan)
    return Fail(plan.error().WithContext("--plan").message());

  toile::daemon::PauseGate pause;
  std::atomic<toile::daemon::Service*> service{nullptr};  // --storage: the service's scan
  toile::SignalWatch stop({SIGUSR1, SIGUSR2}, OnSignal(pause, service));
  if (a.session.empty()) return ServeStorage(*config, a, stop.stop_token(), service);
  if (a.process_only) return Process(*config, a.session, stop.stop_token());
  return RunOneSession(*config, a, stop.stop_token(), pause);
} catch (...) {
  return toile::ReportEscapedException("toiled");
}
