// toiled: runs a scan session on the rig its configuration describes (the simulated rig by
// default), recording every frame; resumes an interrupted session; SIGTERM or SIGINT finishes
// the frame under way, writes the stop document (abort) and exits 0.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <thread>

#include "toile/core/log.h"
#include "toile/daemon/session.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toiled: error: %s\n", message.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"toiled: the Toile rig daemon. Runs a scan session into a recording."};
  app.footer(
      "Examples:\n"
      "  toiled --session sessions/one                          the simulated rig "
      "(etc/toile-sim.yaml)\n"
      "  toiled --config rig.yaml --session sessions/two        a real rig (docs/devices.md)\n"
      "  toiled --config rig.yaml --session sessions/two --resume   continue after a crash\n"
      "SIGTERM or Ctrl-C stops after the frame under way; the session ends with exit status "
      "'abort'.\n"
      "Exit status: 0 done or stopped, 1 failed, 2 paused on a full disk (resume it once space is "
      "made).");
  std::string config_file = toile::daemon::DefaultConfigPath().string(), session, log_level;
  bool resume = false;
  app.add_option("--config", config_file, "rig configuration (YAML)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  app.add_option("--session", session, "session directory (a recording)")->required();
  app.add_flag("--resume", resume, "continue the interrupted session in --session");
  app.add_option("--log-level", log_level, "log levels, e.g. 'info' or 'warn,toiled=debug'");
  CLI11_PARSE(app, argc, argv);
  if (!log_level.empty()) {
    if (auto ok = toile::SetLogLevels(log_level); !ok) return Fail(ok.error().message());
  }

  auto config = toile::daemon::LoadDaemonConfig(config_file);
  if (!config) return Fail(config.error().message());

  // Signals are taken by a thread of their own; they ask the session to stop.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::stop_source stop;
  std::jthread watcher([&](std::stop_token done) {
    while (!done.stop_requested()) {
      timespec wait{0, 100'000'000};
      const int signal = sigtimedwait(&signals, nullptr, &wait);
      if (signal > 0) {
        toile::Logger("toiled")->warn("signal {}: stopping after the frame under way", signal);
        stop.request_stop();
      }
    }
  });

  auto log = toile::Logger("toiled");
  int last_percent = -1;
  auto report = toile::daemon::RunSession(
      *config, {session, resume, config_file}, stop.get_token(),
      [&](const toile::sim::ScanProgress& p) {
        const int percent = p.total ? 100 * p.done / p.total : 100;
        if (percent / 10 != last_percent / 10)
          log->info("{}/{} frames ({}%) {}", p.done, p.total, percent, p.step_id);
        last_percent = percent;
      });
  watcher.request_stop();
  if (!report) return Fail(report.error().message());
  log->info("session {}: {} events, {} reconnects, exit status {}{}", session, report->events,
            report->reconnects, toile::EnumToString(report->exit),
            report->reason.empty() ? "" : ": " + report->reason);
  if (!report->stopped) return 2;
  return report->exit == toile::ExitStatus::kFail ? 1 : 0;
}
