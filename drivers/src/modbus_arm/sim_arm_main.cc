// toile-sim-arm: the light arm's Modbus controller, simulated (see sim_arm_server.h).
#include <CLI/CLI.hpp>
#include <cstdio>

#include "toile/core/config.h"
#include "toile/core/signals.h"
#include "toile/drivers/sim_arm_server.h"

namespace {

int Fail(const std::string& message) {
  std::fprintf(stderr, "toile-sim-arm: error: %s\n", message.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace toile::drivers;
  CLI::App app{
      "toile-sim-arm: a simulated light-arm controller serving the arm's Modbus register map."};
  app.footer(
      "Examples:\n"
      "  toile-sim-arm --tcp 127.0.0.1:1502                       serve Modbus TCP\n"
      "  socat pty,raw,echo=0,link=/tmp/arm pty,raw,echo=0,link=/tmp/ctl &\n"
      "  toile-sim-arm --rtu /tmp/arm --baud 19200                 serve Modbus RTU on a pty\n"
      "  toile-sim-arm --tcp 127.0.0.1:0 --fault-rate 0.05         fault 5 % of the requests\n"
      "It runs until SIGINT or SIGTERM, then prints what it served.");
  std::string tcp, rtu, config, register_map, kinds = "exception,delay,drop";
  int baud = 19200;
  std::string parity = "N";
  double rate = -1, delay_ms = -1;
  bool stuck_busy = false;
  uint64_t seed = 0;
  auto* where = app.add_option_group("transport");
  where->add_option("--tcp", tcp, "HOST:PORT to listen on (port 0: any free port, printed)");
  where->add_option("--rtu", rtu, "serial device to serve RTU on");
  where->require_option(1);
  app.add_option("--baud", baud, "RTU baud rate")->capture_default_str();
  app.add_option("--parity", parity, "RTU parity: N, E or O")
      ->check(CLI::IsMember({"N", "E", "O"}))
      ->capture_default_str();
  app.add_option("--config", config,
                 "YAML with the server's options (map, motion, limits, home, start, faults)")
      ->check(CLI::ExistingFile);
  app.add_option("--register-map", register_map, "register map YAML (etc/arm-registers.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("--fault-rate", rate, "fraction of requests faulted, 0..1");
  app.add_option("--fault-kinds", kinds, "comma-separated: exception, delay, drop")
      ->capture_default_str();
  app.add_option("--delay-ms", delay_ms, "how late a delayed reply comes");
  app.add_flag("--stuck-busy", stuck_busy, "the busy bit never clears after a move");
  app.add_option("--seed", seed, "fault sequence seed");
  CLI11_PARSE(app, argc, argv);

  SimArmServerOptions options;
  if (!config.empty()) {
    auto loaded = toile::LoadConfigFile<SimArmServerOptions>(config);
    if (!loaded) return Fail(loaded.error().message());
    options = *loaded;
  }
  if (!register_map.empty()) {
    auto map = toile::LoadConfigFile<ArmRegisterMap>(register_map);
    if (!map) return Fail(map.error().message());
    options.map = *map;
  }
  if (rate >= 0) options.faults.rate = rate;
  if (delay_ms >= 0) options.faults.delay_ms = delay_ms;
  if (seed) options.faults.seed = seed;
  if (stuck_busy) options.faults.stuck_busy = true;
  if (app.count("--fault-kinds")) {
    options.faults.exception = kinds.find("exception") != std::string::npos;
    options.faults.delay = kinds.find("delay") != std::string::npos;
    options.faults.drop = kinds.find("drop") != std::string::npos;
  }

  // Before the server's threads start, so that none of them is interrupted.
  toile::SignalWatch signals;

  toile::Result<std::unique_ptr<SimArmServer>> server =
      std::unexpected(toile::Error(toile::ErrorCode::kInternal, ""));
  if (!tcp.empty()) {
    const auto colon = tcp.rfind(':');
    if (colon == std::string::npos) return Fail(fmt::format("--tcp '{}' is not HOST:PORT", tcp));
    int port = 0;
    try {
      port = std::stoi(tcp.substr(colon + 1));
    } catch (const std::exception&) {
      return Fail(fmt::format("--tcp '{}': the port is not a number", tcp));
    }
    server = SimArmServer::ListenTcp(options, tcp.substr(0, colon), port);
    if (server)
      std::printf("toile-sim-arm: listening on %s:%d\n", tcp.substr(0, colon).c_str(),
                  (*server)->port());
  } else {
    server = SimArmServer::OpenRtu(options, rtu, baud, parity[0]);
    if (server)
      std::printf("toile-sim-arm: serving RTU unit %d on %s\n", options.map.unit_id, rtu.c_str());
  }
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
}
