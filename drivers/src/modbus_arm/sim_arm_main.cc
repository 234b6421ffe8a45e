// toile-sim-arm: the light arm's Modbus controller, simulated (see sim_arm_server.h).
#include <CLI/CLI.hpp>
#include <cstdio>

#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/signals.h"
#include "toile/drivers/sim_arm_server.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toile-sim-arm: error: %s\n", message.c_str());
  return 1;
}

}  // namespace

namespace {

struct Args {
  std::string tcp, rtu, config, register_map, kinds = "exception,delay,drop", parity = "N";
  int baud = 19200;
  double rate = -1, delay_ms = -1;
  bool stuck_busy = false;
  uint64_t seed = 0;
};

void AddOptions(CLI::App& app, Args& a) {
  app.footer(
      "Examples:\n"
      "  toile-sim-arm --tcp 127.0.0.1:1502                       serve Modbus TCP\n"
      "  socat pty,raw,echo=0,link=/tmp/arm pty,raw,echo=0,link=/tmp/ctl &\n"
      "  toile-sim-arm --rtu /tmp/arm --baud 19200                 serve Modbus RTU on a pty\n"
      "  toile-sim-arm --tcp 127.0.0.1:0 --fault-rate 0.05         fault 5 % of the requests\n"
      "It runs until SIGINT or SIGTERM, then prints what it served.");
  auto* where = app.add_option_group("transport");
  where->add_option("--tcp", a.tcp, "HOST:PORT to listen on (port 0: any free port, printed)");
  where->add_option("--rtu", a.rtu, "serial device to serve RTU on");
  where->require_option(1);
  app.add_option("--baud", a.baud, "RTU baud rate")->capture_default_str();
  app.add_option("--parity", a.parity, "RTU parity: N, E or O")
      ->check(CLI::IsMember({"N", "E", "O"}))
      ->capture_default_str();
  app.add_option("--config", a.config,
                 "YAML with the server's options (map, motion, limits, home, start, faults)")
      ->check(CLI::ExistingFile);
  app.add_option("--register-map", a.register_map, "register map YAML (etc/arm-registers.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("--fault-rate", a.rate, "fraction of requests faulted, 0..1");
  app.add_option("--fault-kinds", a.kinds, "comma-separated: exception, delay, drop")
      ->capture_default_str();
  app.add_option("--delay-ms", a.delay_ms, "how late a delayed reply comes");
  app.add_flag("--stuck-busy", a.stuck_busy, "the busy bit never clears after a move");
  app.add_option("--seed", a.seed, "fault sequence seed");
}

// The server's options: --config's file, then --register-map's, then the flags given.
toile::Result<toile::drivers::SimArmServerOptions> ServerOptions(const CLI::App& app,
                                                                 const Args& a) {
  toile::drivers::SimArmServerOptions options;
  if (!a.config.empty()) {
    TOILE_ASSIGN_OR_RETURN(options,
                           toile::LoadConfigFile<toile::drivers::SimArmServerOptions>(a.config));
  }
  if (!a.register_map.empty()) {
    TOILE_ASSIGN_OR_RETURN(options.map,
                           toile::LoadConfigFile<toile::drivers::ArmRegisterMap>(a.register_map));
  }
  if (a.rate >= 0) options.faults.rate = a.rate;
  if (a.delay_ms >= 0) options.faults.delay_ms = a.delay_ms;
  if (a.seed) options.faults.seed = a.seed;
  if (a.stuck_busy) options.faults.stuck_busy = true;
  if (app.count("--fault-kinds")) {
    options.faults.exception = a.kinds.find("exception") != std::string::npos;
    options.faults.delay = a.kinds.find("delay") != std::string::npos;
    options.faults.drop = a.kinds.find("drop") != std::string::npos;
  }
  return options;
}

// The server on --tcp or --rtu, its address printed.
toile::Result<std::unique_ptr<toile::drivers::SimArmServer>> OpenServer(
    const toile::drivers::SimArmServerOptions& options, const Args& a) {
  using toile::drivers::SimArmServer;
  if (a.tcp.empty()) {
    TOILE_ASSIGN_OR_RETURN(auto server, SimArmServer::OpenRtu(options, a.rtu, a.baud, a.parity[0]));
    std::printf("toile-sim-arm: serving RTU unit %d on %s\n", options.map.unit_id, a.rtu.c_str());
    return server;
  }
  const auto colon = a.tcp.rfind(':');
  if (colon == std::string::npos)
    return toile::MakeError(toile::ErrorCode::kInvalidArgument, "--tcp '{}' is not HOST:PORT",
                            a.tcp);
  int port = 0;
  try {
    port = std::stoi(a.tcp.substr(colon + 1));
  } catch (const std::exception&) {
    return toile::MakeError(toile::ErrorCode::kInvalidArgument,
                            "--tcp '{}': the port is not a number", a.tcp);
  }
  TOILE_ASSIGN_OR_RETURN(auto server,
                         SimArmServer::ListenTcp(options, a.tcp.substr(0, colon), port));
  std::printf("toile-sim-arm: listening on %s:%d\n", a.tcp.substr(0, colon).c_str(),
              server->port());
  return server;
}

}  // namespace

// Anything thrown past the commands (out of memory, a library's exception) ends the program
// with its message, not std::terminate.
int main(int argc, char** argv) try {
  CLI::App app{
      "toile-sim-arm: a simulated light-arm controller serving the arm's Modbus register map."};
  Args a;
  AddOptions(app, a);
  CLI11_PARSE(app, argc, argv);
  auto options = ServerOptions(app, a);
  if (!options) return Fail(options.error().message());
  // Before the server's threads start, so that none of them is interrupted.
  toile::SignalWatch signals;
  auto server = OpenServer(*options, a);
  if (!server) return Fail(server.error().message());
  std::fflush(stdout);
  (*server)->Start();
  signals.Wait();
  (*server)->Shutdown();
  const auto stats = (*server)->GetStats();
  std::printf(
      "toile-sim-arm: %llu requests, %zu commands, %llu connections; faults: %llu exceptions, %llu "
      "delays, "
      "%llu drops\n",
      static_cast<unsigned long long>(stats.requests), (*server)->Log().size(),
      static_cast<unsigned long long>(stats.connections),
      static_cast<unsigned long long>(stats.exceptions),
      static_cast<unsigned long long>(stats.delays), static_cast<unsigned long long>(stats.drops));
  return 0;
} catch (...) {
  return toile::ReportEscapedException("toile-sim-arm");
}
