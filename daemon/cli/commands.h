// The toile tool's subcommands register themselves on the CLI11 app; each sets `exit_code`.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "toile/core/config.h"

namespace toile::cli {

void AddSimCommands(CLI::App& app, int& exit_code);
void AddDecodeCommand(CLI::App& app, int& exit_code);
void AddHeightfieldCommand(CLI::App& app, int& exit_code);
void AddCalibrateCommand(CLI::App& app, int& exit_code);
void AddLocaliseCommand(CLI::App& app, int& exit_code);
void AddFitCommand(CLI::App& app, int& exit_code);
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
