// toiled's tests on the small simulated rig: its rig file (tests/sim/data/small-rig.yaml) at one
// sample a pixel, toiled's configuration for it, and toiled run on a session of it.
#pragma once

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

extern char** environ;

namespace toile::testing {

struct SmallRig {
  int frame_interval_ms = 0;  // the camera's frame period; 0: as fast as it renders
  std::string rings = "[{elevation_deg: 40, count: 6}]";  // the reflectance scan's lamps
  std::string reflectance_exposures_us = "[5000]";        // the frames of each lamp
  std::string camera_extra;  // appended inside the camera's section (", faults: {...}")
  std::string extra;         // appended to the configuration (whole sections)
};

// toiled's devices section for the simulated rig of DIR/rig.yaml; `camera_extra` goes inside the
// camera's mapping (", faults: {...}").
inline std::string SimDevices(const std::string& camera_extra = "") {
  return "devices:\n"
         "  camera: {driver: sim, rig: rig.yaml, serial: CAM" +
         camera_extra +
         "}\n"
         "  projector: {driver: sim, rig: rig.yaml}\n"
         "  arm: {driver: sim, rig: rig.yaml}\n";
}

// Writes DIR/rig.yaml and DIR/toiled.yaml; returns the latter.
inline std::filesystem::path WriteSmallRig(const std::filesystem::path& dir,
                                           const SmallRig& rig = {}) {
  std::ifstream in(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string rig_file = text.str();
  const std::string spp = "  samples_per_pixel: 4\n";
  std::string replacement = "  samples_per_pixel: 1\n";
  if (rig.frame_interval_ms > 0)
    replacement += "  frame_interval_ms: " + std::to_string(rig.frame_interval_ms) + "\n";
  rig_file.replace(rig_file.find(spp), spp.size(), replacement);
  std::ofstream(dir / "rig.yaml") << rig_file;
  std::ofstream(dir / "toiled.yaml")
      << SimDevices(rig.camera_extra) << "scan:\n"
      << "  geometry_exposures_us: [4000]\n"
      << "  reflectance_exposures_us: " << rig.reflectance_exposures_us << "\n"
      << "  phase_steps: 4\n"
      << "  rings: " << rig.rings << "\n"
      << "storage: {margin_mb: 1}\n"
      << rig.extra;
  return dir / "toiled.yaml";
}

// toiled with `arguments`, its stderr appended to `log` (stdout dropped), `env` added to this
// process's environment; 0 when it cannot be started.
inline pid_t SpawnToiled(const std::vector<std::string>& arguments,
                         const std::filesystem::path& log = "/dev/null",
                         const std::vector<std::string>& env = {}) {
  const std::string program = std::string(TOILE_BINARY_DIR) + "/daemon/toiled";
  std::vector<std::string> args{program};
  args.insert(args.end(), arguments.begin(), arguments.end());
  std::vector<std::string> environment(env);
  for (char** e = environ; *e; ++e) environment.emplace_back(*e);
  std::vector<char*> argv, envp;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : environment) envp.push_back(e.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, 2, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_addopen(&files, 1, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, program.c_str(), &files, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&files);
  return spawned == 0 ? pid : 0;
}

// toiled --config CONFIG --session SESSION --no-process [--resume] (as SpawnToiled).
inline pid_t SpawnSessionToiled(const std::filesystem::path& config,
                                const std::filesystem::path& session, bool resume,
                                const std::filesystem::path& log = "/dev/null",
                                const std::vector<std::string>& env = {}) {
  std::vector<std::string> args{"--config", config.string(), "--session", session.string(),
                                "--no-process"};
  if (resume) args.push_back("--resume");
  return SpawnToiled(args, log, env);
}

// The resident set of `pid` in KiB; 0 once it has gone (a zombie has no VmRSS either).
inline long ResidentKib(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.starts_with("VmRSS:")) return std::stol(line.substr(6));
  return 0;
}

// The exit status of `pid`, 128 + the signal when a signal ended it.
inline int WaitExit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace toile::testing
