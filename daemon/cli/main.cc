#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "commands.h"
#include "toile/core/error.h"
#include "toile/core/log.h"

namespace toile::cli {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toile: error: %s\n", message.c_str());
  return 1;
}

namespace {

size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  std::iota(row.begin(), row.end(), size_t(0));
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// "'scna' is not a 'toile' command (the nearest: scan); ..." for the first word that should name
// a subcommand and does not, walking the words as CLI11 would (an option's value is skipped).
std::optional<std::string> UnknownCommand(CLI::App& app, int argc, char** argv) {
  CLI::App* level = &app;
  std::string path = "toile";
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    const auto commands = level->get_subcommands([](CLI::App*) { return true; });
    if (word == "--") return std::nullopt;
    if (word.starts_with("-")) {
      const CLI::Option* option = level->get_option_no_throw(word.substr(0, word.find('=')));
      if (option && option->get_items_expected_max() > 0 && word.find('=') == std::string::npos)
        ++i;  // its value
      continue;
    }
    if (commands.empty()) return std::nullopt;  // positional arguments from here on
    CLI::App* next = nullptr;
    std::vector<std::pair<size_t, std::string>> near;
    for (CLI::App* command : commands) {
      if (command->check_name(word)) next = command;
      const std::string& name = command->get_name();
      const size_t d = name.starts_with(word) ? 0 : EditDistance(word, name);
      if (d <= 2 && d < name.size()) near.emplace_back(d, name);
    }
    if (next) {
      level = next;
      path += " " + word;
      continue;
    }
    std::sort(near.begin(), near.end());
    std::string names;
    for (size_t k = 0; k < near.size() && k < 3; ++k) names += (k ? ", " : "") + near[k].second;
    return fmt::format("'{}' is not a '{}' command{}; '{} --help' lists them", word, path,
                       names.empty() ? std::string() : fmt::format(" (the nearest: {})", names),
                       path);
  }
  return std::nullopt;
}

// Every required option and argument missing on the chosen commands, at once.
void Missing(const CLI::App& app, std::string path, std::vector<std::string>& out) {
  for (const CLI::Option* option : app.get_options())
    if (option->get_required() && option->count() == 0)
      out.push_back(fmt::format("{} {}", path, option->get_name()));
  for (const CLI::App* command : app.get_subcommands())
    Missing(*command, path + " " + command->get_name(), out);
}

}  // namespace
}  // namespace toile::cli

// Anything thrown past the commands (out of memory, a library's exception) ends the program
// with its message, not std::terminate.
int main(int argc, char** argv) try {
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
  toile::cli::AddVerifyCommand(app, exit_code);
  toile::cli::AddFitCommand(app, exit_code);
  toile::cli::AddFuseCommand(app, exit_code);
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
  if (auto unknown = toile::cli::UnknownCommand(app, argc, argv)) {
    std::fprintf(stderr, "toile: error: %s\n", unknown->c_str());
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::RequiredError& e) {
    std::vector<std::string> missing;
    toile::cli::Missing(app, "toile", missing);
    if (missing.empty()) {  // no command given where one is needed
      std::string path = "toile";
      for (const CLI::App* level = &app; !level->get_subcommands().empty();) {
        level = level->get_subcommands().front();
        path += " " + level->get_name();
      }
      std::fprintf(stderr, "toile: error: give a command: '%s --help' lists them\n", path.c_str());
      return 2;
    }
    std::string text;
    for (const std::string& m : missing) text += "\n  " + m;
    std::fprintf(stderr, "toile: error: missing (see --help):%s\n", text.c_str());
    return 2;
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return exit_code;
} catch (...) {
  return toile::ReportEscapedException("toile");
}
