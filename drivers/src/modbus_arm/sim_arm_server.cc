#include "toile/drivers/sim_arm_server.h"

#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>

#include "modbus_util.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

constexpr double kPollMs = 50;  // how often a serving loop looks at its stop token

int MaxAddress(std::initializer_list<int> addresses) { return std::max(addresses); }

uint16_t ReadU16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

}  // namespace

Status SimArmFaults::Validate() const {
  return Check()
      .InRange("rate", rate, 0.0, 1.0)
      .That(rate == 0 || exception || delay || drop, "rate",
            "needs at least one fault kind enabled")
      .NonNegative("delay_ms", delay_ms)
      .Done();
}

Status SimArmServerOptions::Validate() const {
  return Check()
      .Nested("map", map.Validate())
      .Nested("motion", motion.Validate())
      .Nested("limits", limits.Validate())
      .Nested("faults", faults.Validate())
      .That(static_cast<bool>(limits.Contains(home)), "home", "must lie inside the limits")
      .Done();
}

SimArmServer::SimArmServer(SimArmServerOptions options, modbus_t* ctx, bool tcp)
    : options_(options),
      ctx_(ctx),
      tcp_(tcp),
      motion_(options_.motion, options_.start),
      random_(options_.faults.seed) {
  const auto& h = options_.map.holding;
  const auto& i = options_.map.input;
  mapping_ = modbus_mapping_new(
      0, 0,
      MaxAddress({h.target_azimuth, h.target_elevation, h.command_sequence, h.command, h.lamp_on,
                  h.lamp_intensity}) +
          1,
      MaxAddress({i.status, i.azimuth, i.elevation, i.accepted_sequence, i.fault_code}) + 1);
  UpdateInputs(ArmMotion::Clock::now());
}

SimArmServer::~SimArmServer() {
  Shutdown();
  if (listen_fd_ >= 0) close(listen_fd_);
  if (mapping_) modbus_mapping_free(mapping_);
  modbus_close(ctx_);
  modbus_free(ctx_);
}

Result<std::unique_ptr<SimArmServer>> SimArmServer::ListenTcp(SimArmServerOptions options,
                                                              const std::string& host, int port) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  modbus_t* ctx = modbus_new_tcp(host.c_str(), port);
  if (!ctx)
    return MakeError(ErrorCode::kInvalidArgument, "toile-sim-arm: bad address {}:{}", host, port);
  std::unique_ptr<SimArmServer> server(new SimArmServer(options, ctx, true));
  server->listen_fd_ = modbus_tcp_listen(ctx, 8);
  if (server->listen_fd_ < 0) {
    return MakeError(ErrorCode::kIo, "toile-sim-arm: cannot listen on {}:{}: {}", host, port,
                     strerror(errno));
  }
  sockaddr_in address{};
  socklen_t length = sizeof address;
  getsockname(server->listen_fd_, reinterpret_cast<sockaddr*>(&address), &length);
  server->port_ = ntohs(address.sin_port);
  return server;
}

Result<std::unique_ptr<SimArmServer>> SimArmServer::OpenRtu(SimArmServerOptions options,
                                                            const std::string& device, int baud,
                                                            char parity) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  modbus_t* ctx = modbus_new_rtu(device.c_str(), baud, parity, 8, 1);
  if (!ctx)
    return MakeError(ErrorCode::kInvalidArgument, "toile-sim-arm: bad serial settings for {}",
                     device);
  modbus_set_slave(ctx, options.map.unit_id);
  std::unique_ptr<SimArmServer> server(new SimArmServer(options, ctx, false));
  if (modbus_connect(ctx) == -1) {
    return MakeError(ErrorCode::kNotFound, "toile-sim-arm: cannot open serial device {}: {}",
                     device, modbus_strerror(errno));
  }
  return server;
}

void SimArmServer::Start() {
  thread_ = std::jthread([this](std::stop_token stop) { Run(stop); });
}

void SimArmServer::Shutdown() {
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
}

void SimArmServer::Run(std::stop_token stop) {
  SetTimeout(ctx_, TimeoutKind::kIndication, tcp_ ? 1000 : kPollMs);
  if (tcp_) {
    RunTcp(stop);
  } else {
    RunRtu(stop);
  }
}

void SimArmServer::RunTcp(const std::stop_token& stop) {
  std::vector<int> clients;
  std::vector<uint8_t> query(MODBUS_TCP_MAX_ADU_LENGTH);
  while (!stop.stop_requested()) {
    fd_set ready;
    FD_ZERO(&ready);
    FD_SET(listen_fd_, &ready);
    int max_fd = listen_fd_;
    for (int fd : clients) {
      FD_SET(fd, &ready);
      max_fd = std::max(max_fd, fd);
    }
    timeval wait{0, static_cast<suseconds_t>(kPollMs * 1000)};
    if (select(max_fd + 1, &ready, nullptr, nullptr, &wait) <= 0) continue;
    if (FD_ISSET(listen_fd_, &ready)) {
      const int fd = accept(listen_fd_, nullptr, nullptr);
      if (fd >= 0) {
        const int one = 1;
        setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        clients.push_back(fd);
        std::lock_guard lock(mutex_);
        ++stats_.connections;
      }
    }
    for (auto it = clients.begin(); it != clients.end();) {
      if (!FD_ISSET(*it, &ready)) {
        ++it;
        continue;
      }
      modbus_set_socket(ctx_, *it);
      const int n = modbus_receive(ctx_, query.data());
      if (n == -1 || (n > 0 && !Handle(query.data(), n))) {
        close(*it);
        it = clients.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (int fd : clients) close(fd);
}

void SimArmServer::RunRtu(const std::stop_token& stop) {
  std::vector<uint8_t> query(MODBUS_RTU_MAX_ADU_LENGTH);
  while (!stop.stop_requested()) {
    const int n = modbus_receive(ctx_, query.data());
    if (n > 0) {
      Handle(query.data(), n);
    } else if (n == -1 && errno != ETIMEDOUT) {
      modbus_flush(ctx_);  // a garbled frame (bad CRC, noise): wait for the next one
    }
  }
}

SimArmServer::Fault SimArmServer::DrawFault() {
  const SimArmFaults& f = options_.faults;
  if (f.rate <= 0 || std::uniform_real_distribution<double>(0, 1)(random_) >= f.rate)
    return Fault::kNone;
  std::vector<Fault> kinds;
  if (f.exception) kinds.push_back(Fault::kException);
  if (f.delay) kinds.push_back(Fault::kDelay);
  if (f.drop) kinds.push_back(Fault::kDrop);
  return kinds[std::uniform_int_distribution<size_t>(0, kinds.size() - 1)(random_)];
}

bool SimArmServer::Handle(const uint8_t* query, int length) {
  Fault fault;
  double delay_ms;
  bool act_before_drop;
  {
    std::lock_guard lock(mutex_);
    ++stats_.requests;
    fault = DrawFault();
    delay_ms = options_.faults.delay_ms;
    act_before_drop = std::uniform_int_distribution<int>(0, 1)(random_) == 1;
    if (fault == Fault::kException) ++stats_.exceptions;
    if (fault == Fault::kDelay) ++stats_.delays;
    if (fault == Fault::kDrop) ++stats_.drops;
  }
  if (fault == Fault::kException) {
    modbus_reply_exception(ctx_, query, MODBUS_EXCEPTION_SLAVE_OR_SERVER_BUSY);
    return true;
  }
  if (fault == Fault::kDelay) {
    SleepMilliseconds(delay_ms);
  }
  std::lock_guard lock(mutex_);
  UpdateInputs(ArmMotion::Clock::now());
  if (fault == Fault::kDrop) {
    if (act_before_drop) {
      ApplyWrite(query, length);
      AfterWrite(query, length);
    }
    return !tcp_;  // TCP: the connection closes; RTU: the reply is never sent
  }
  modbus_reply(ctx_, query, length, mapping_);
  AfterWrite(query, length);
  return true;
}

void SimArmServer::ApplyWrite(const uint8_t* query, int length) {
  const int hl = modbus_get_header_length(ctx_);
  if (length < hl + 5) return;
  const int function = query[hl];
  const int address = ReadU16(query + hl + 1);
  if (function == MODBUS_FC_WRITE_SINGLE_REGISTER && address < mapping_->nb_registers) {
    mapping_->tab_registers[address] = ReadU16(query + hl + 3);
  } else if (function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS) {
    const int count = ReadU16(query + hl + 3);
    if (address + count > mapping_->nb_registers || length < hl + 6 + 2 * count) return;
    for (int k = 0; k < count; ++k)
      mapping_->tab_registers[address + k] = ReadU16(query + hl + 6 + 2 * k);
  }
}

void SimArmServer::AfterWrite(const uint8_t* query, int length) {
  const int hl = modbus_get_header_length(ctx_);
  if (length < hl + 5) return;
  const int function = query[hl];
  const int address = ReadU16(query + hl + 1);
  const int count = function == MODBUS_FC_WRITE_SINGLE_REGISTER      ? 1
                    : function == MODBUS_FC_WRITE_MULTIPLE_REGISTERS ? ReadU16(query + hl + 3)
                                                                     : 0;
  const int command = options_.map.holding.command;
  if (count > 0 && command >= address && command < address + count &&
      command < mapping_->nb_registers) {
    Execute(mapping_->tab_registers[options_.map.holding.command_sequence],
            mapping_->tab_registers[command]);
  }
  UpdateInputs(ArmMotion::Clock::now());
}

void SimArmServer::Execute(uint16_t sequence, uint16_t command) {
  if (sequence == accepted_) {
    ++stats_.duplicates;
    return;
  }
  accepted_ = sequence;
  const auto& map = options_.map;
  const auto& c = map.commands;
  const auto now = ArmMotion::Clock::now();
  Executed done{sequence,
                command,
                {map.AngleDegrees(mapping_->tab_registers[map.holding.target_azimuth]),
                 map.AngleDegrees(mapping_->tab_registers[map.holding.target_elevation])},
                true};
  auto refuse = [&](ArmFault code) {
    fault_code_ = static_cast<uint16_t>(code);
    done.accepted = false;
  };
  if (command == c.move) {
    if (estopped_) {
      refuse(ArmFault::kEmergencyStopped);
    } else if (!homed_) {
      refuse(ArmFault::kNotHomed);
    } else if (!options_.limits.Contains(done.target)) {
      refuse(ArmFault::kTargetOutsideLimits);
    } else {
      motion_.Start(done.target, now);
      moved_ = true;
      if (listener_.move) listener_.move(done.target);
    }
  } else if (command == c.home) {
    if (estopped_) {
      refuse(ArmFault::kEmergencyStopped);
    } else {
      motion_.Start(options_.home, now);
      homing_ = true;
      homed_ = false;
      moved_ = true;
      if (listener_.move) listener_.move(options_.home);
    }
  } else if (command == c.stop) {
    motion_.Stop(now);
    homing_ = false;
    if (listener_.stop) listener_.stop();
  } else if (command == c.emergency_stop) {
    motion_.Stop(now);
    homing_ = false;
    if (listener_.stop) listener_.stop();
    estopped_ = true;
    mapping_->tab_registers[map.holding.lamp_on] = 0;
  } else if (command == c.clear_emergency_stop) {
    estopped_ = false;
  } else if (command == c.clear_fault) {
    fault_code_ = 0;
  } else {
    refuse(ArmFault::kUnknownCommand);
  }
  log_.push_back(done);
}

void SimArmServer::UpdateInputs(ArmMotion::Clock::time_point now) {
  const auto& map = options_.map;
  const ArmMotion::State state = motion_.At(now);
  if (homing_ && state.settled) {
    homing_ = false;
    homed_ = true;
  }
  const bool busy = !state.settled || (options_.faults.stuck_busy && moved_);
  const bool lamp = mapping_->tab_registers[map.holding.lamp_on] != 0 && !estopped_;
  const double intensity = map.Intensity(mapping_->tab_registers[map.holding.lamp_intensity]);
  if (listener_.lamp && lamp_told_ != std::pair{lamp, intensity}) {
    listener_.lamp(lamp, intensity);
    lamp_told_ = std::pair{lamp, intensity};
  }
  const auto& b = map.status_bits;
  uint16_t status = 0;
  status |= busy << b.busy;
  status |= homed_ << b.homed;
  status |= (fault_code_ != 0) << b.fault;
  status |= estopped_ << b.emergency_stop;
  status |= lamp << b.lamp;
  auto counts = [&](double degrees) { return map.AngleCounts(degrees).value_or(0); };
  uint16_t* in = mapping_->tab_input_registers;
  in[map.input.status] = status;
  in[map.input.azimuth] = counts(state.position.azimuth_deg);
  in[map.input.elevation] = counts(state.position.elevation_deg);
  in[map.input.accepted_sequence] = accepted_;
  in[map.input.fault_code] = fault_code_;
}

void SimArmServer::SetListener(SimArmListener listener) {
  std::lock_guard lock(mutex_);
  listener_ = std::move(listener);
  lamp_told_.reset();
}

void SimArmServer::SetFaults(const SimArmFaults& faults) {
  std::lock_guard lock(mutex_);
  options_.faults = faults;
  random_.seed(faults.seed);
}

std::vector<SimArmServer::Executed> SimArmServer::Log() const {
  std::lock_guard lock(mutex_);
  return log_;
}

SimArmServer::Stats SimArmServer::GetStats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

ArmPosition SimArmServer::Position() const {
  std::lock_guard lock(mutex_);
  return motion_.At(ArmMotion::Clock::now()).position;
}

}  // namespace toile::drivers
