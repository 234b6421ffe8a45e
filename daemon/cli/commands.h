// The toile tool's subcommands register themselves on the CLI11 app; each sets `exit_code`.
#pragma once

#include <CLI/CLI.hpp>

namespace toile::cli {

void AddSimCommands(CLI::App& app, int& exit_code);
void AddDecodeCommand(CLI::App& app, int& exit_code);
void AddHeightfieldCommand(CLI::App& app, int& exit_code);
void AddCalibrateCommand(CLI::App& app, int& exit_code);
void AddLocaliseCommand(CLI::App& app, int& exit_code);
// Adds `sim compare-map`; AddSimCommands first.
void AddCompareCommand(CLI::App& app, int& exit_code);

// Prints "toile: error: <message>" on stderr and returns 1.
int Fail(const std::string& message);

}  // namespace toile::cli
