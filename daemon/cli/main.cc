#include <CLI/CLI.hpp>
#include <cstdio>

#include "commands.h"
#include "toile/core/log.h"

namespace toile::cli {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toile: error: %s\n", message.c_str());
  return 1;
}

}  // namespace toile::cli

int main(int argc, char** argv) {
  CLI::App app{"toile: digitise paintings with their relief, and show them again in real time."};
  app.footer(
      "Examples:\n"
      "  toile sim generate --seed 7 --out truth/          ground truth of a synthetic painting\n"
      "  toile sim scan --config etc/sim-rig.yaml --out session/   a full scan on the simulated "
      "rig\n"
      "  toile decode session/ --calibration session/truth/calibration.yaml --out map.exr   its 3D "
      "map\n"
      "  toile sim scan --plan calibration --out cal/ && toile calibrate projector cal/ --out "
      "calibration.yaml\n"
      "  toile scan standard --watch                      a scan on toiled's rig (the control "
      "API)\n"
      "Run 'toile COMMAND --help' for the options of each command.");
  app.require_subcommand(1);
  std::string log_level;
  app.add_option("--log-level", log_level,
                 "log levels, e.g. 'info' or 'warn,sim=debug' (also TOILE_LOG_LEVEL)");
  int exit_code = 0;
  toile::cli::AddSimCommands(app, exit_code);
  toile::cli::AddDecodeCommand(app, exit_code);
  toile::cli::AddHeightfieldCommand(app, exit_code);
  toile::cli::AddCalibrateCommand(app, exit_code);
  toile::cli::AddLocaliseCommand(app, exit_code);
  toile::cli::AddFitCommand(app, exit_code);
  toile::cli::AddRtiCommands(app, exit_code);
  toile::cli::AddRenderCommands(app, exit_code);
  toile::cli::AddCompareCommand(app, exit_code);
  toile::cli::AddClientCommands(app, exit_code);
  toile::cli::AddDemoCommand(app, exit_code);
  app.parse_complete_callback([&] {
    if (!log_level.empty()) {
      if (auto ok = toile::SetLogLevels(log_level); !ok)
        throw CLI::ValidationError("--log-level", ok.error().message());
    }
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return exit_code;
}
