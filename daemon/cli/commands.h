// The toile tool's subcommands register themselves on the CLI11 app; each sets `exit_code`.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <functional>
#include <string>

#include "toile/core/config.h"
#include "toile/core/progress.h"

namespace toile::cli {

void AddSimCommands(CLI::App& app, int& exit_code);
void AddDecodeCommand(CLI::App& app, int& exit_code);
void AddHeightfieldCommand(CLI::App& app, int& exit_code);
void AddCalibrateCommand(CLI::App& app, int& exit_code);
void AddLocaliseCommand(CLI::App& app, int& exit_code);
void AddVerifyCommand(CLI::App& app, int& exit_code);
void AddFitCommand(CLI::App& app, int& exit_code);
void AddFuseCommand(CLI::App& app, int& exit_code);
void AddRtiCommands(CLI::App& app, int& exit_code);
void AddRenderCommands(CLI::App& app, int& exit_code);
// status, sessions, scan, watch, pause, resume, abort, estop: toiled's control API.
void AddClientCommands(CLI::App& app, int& exit_code);
// demo: the main job on the simulated rig through its protocol peers.
void AddDemoCommand(CLI::App& app, int& exit_code);
// Adds `sim compare-map`; AddSimCommands first.
void AddCompareCommand(CLI::App& app, int& exit_code);

// Prints "toile: error: <message>" on stderr and returns 1.
int Fail(const std::string& message);
// The same after the bar's "stopped" line (never "done" before an error).
int Fail(ProgressBar& bar, const std::string& message);
// A (done, total) progress callback that drives `bar` (the total known once the work starts).
std::function<void(int, int)> ProgressTo(ProgressBar& bar);

// Before any work: the directory `--out DIR` names (or an output file's), made if missing,
// writable and with `min_free_mb` free; errors name the flag.
Status PrepareOutputDir(const std::filesystem::path& dir, std::string_view flag,
                        uint64_t min_free_mb = 64);
Status PrepareOutputFile(const std::filesystem::path& file, std::string_view flag,
                         uint64_t min_free_mb = 64);

// A command's `--options FILE` (its defaults when `path` is empty), validated; or why not.
template <typename Options>
Result<Options> LoadOptions(const std::string& path) {
  Options options;
  if (!path.empty()) {
    TOILE_ASSIGN_OR_RETURN(options, LoadConfigFile<Options>(path));
  }
  TOILE_RETURN_IF_ERROR(options.Validate());
  return options;
}

}  // namespace toile::cli
