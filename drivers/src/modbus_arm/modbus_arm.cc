#include "modbus_arm/modbus_arm.h"

#include <modbus/modbus.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <filesystem>
#include <set>
#include <thread>

#include "modbus_util.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

using SteadyClock = std::chrono::steady_clock;

bool IsConnectionError(int e) {
  return e == ECONNRESET || e == EPIPE || e == ENOTCONN || e == EBADF || e == ECONNREFUSED ||
         e == ECONNABORTED || e == EIO || e == ENODEV || e == ENXIO || e == EHOSTUNREACH ||
         e == ENETUNREACH;
}

// Exceptions after which the same request may succeed.
bool IsTransientException(int e) { return e == EMBXSBUSY || e == EMBXACK || e == EMBXSFAIL; }

// Exceptions that mean the arm does not serve what the register map names.
bool IsMapException(int e) { return e == EMBXILADD || e == EMBXILFUN || e == EMBXILVAL; }

Status CheckAddresses(std::string_view table,
                      std::initializer_list<std::pair<std::string_view, int>> fields) {
  std::set<int> seen;
  Check check;
  for (const auto& [name, address] : fields) {
    const std::string key = fmt::format("{}.{}", table, name);
    check.InRange(key, address, 0, 65535);
    check.That(seen.insert(address).second, key,
               fmt::format("register {} is used twice in '{}'", address, table));
  }
  return check.Done();
}

}  // namespace

// --- register map -----------------------------------------------------------------------------

Status ArmRegisterMap::Validate() const {
  const auto& h = holding;
  const auto& i = input;
  const auto& b = status_bits;
  const auto& c = commands;
  TOILE_RETURN_IF_ERROR(CheckAddresses("holding", {{"target_azimuth", h.target_azimuth},
                                                   {"target_elevation", h.target_elevation},
                                                   {"command_sequence", h.command_sequence},
                                                   {"command", h.command},
                                                   {"lamp_on", h.lamp_on},
                                                   {"lamp_intensity", h.lamp_intensity}}));
  TOILE_RETURN_IF_ERROR(CheckAddresses("input", {{"status", i.status},
                                                 {"azimuth", i.azimuth},
                                                 {"elevation", i.elevation},
                                                 {"accepted_sequence", i.accepted_sequence},
                                                 {"fault_code", i.fault_code}}));
  std::set<int> bits;
  Check check;
  for (const auto& [name, bit] : {std::pair<std::string_view, int>{"busy", b.busy},
                                  {"homed", b.homed},
                                  {"fault", b.fault},
                                  {"emergency_stop", b.emergency_stop},
                                  {"lamp", b.lamp}}) {
    const std::string key = fmt::format("status_bits.{}", name);
    check.InRange(key, bit, 0, 15)
        .That(bits.insert(bit).second, key, fmt::format("bit {} is used twice", bit));
  }
  std::set<int> codes;
  for (const auto& [name, code] : {std::pair<std::string_view, int>{"move", c.move},
                                   {"stop", c.stop},
                                   {"home", c.home},
                                   {"emergency_stop", c.emergency_stop},
                                   {"clear_emergency_stop", c.clear_emergency_stop},
                                   {"clear_fault", c.clear_fault}}) {
    const std::string key = fmt::format("commands.{}", name);
    check.InRange(key, code, 1, 65535)
        .That(codes.insert(code).second, key, fmt::format("code {} is used twice", code));
  }
  return check.InRange("unit_id", unit_id, 0, 247)
      .Positive("angle_deg_per_count", angle_deg_per_count)
      .Positive("intensity_per_count", intensity_per_count)
      .That(180.0 / angle_deg_per_count <= 32767, "angle_deg_per_count",
            "must let +-180 degrees fit a signed 16-bit register (at least 0.0055)")
      .That(1.0 / intensity_per_count <= 32767, "intensity_per_count",
            "must let intensity 1 fit 16 bits")
      .Done();
}

Result<uint16_t> ArmRegisterMap::AngleCounts(double degrees) const {
  const double counts = std::round(degrees / angle_deg_per_count);
  if (!std::isfinite(counts) || counts < -32768 || counts > 32767) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{} degrees does not fit a 16-bit register at {} degrees per count", degrees,
                     angle_deg_per_count);
  }
  return static_cast<uint16_t>(static_cast<int16_t>(counts));
}

double ArmRegisterMap::AngleDegrees(uint16_t counts) const {
  return static_cast<int16_t>(counts) * angle_deg_per_count;
}

Result<uint16_t> ArmRegisterMap::IntensityCounts(double intensity) const {
  if (!(intensity >= 0 && intensity <= 1)) {
    return MakeError(ErrorCode::kInvalidArgument, "lamp intensity {} is outside [0, 1]", intensity);
  }
  return static_cast<uint16_t>(std::lround(intensity / intensity_per_count));
}

double ArmRegisterMap::Intensity(uint16_t counts) const { return counts * intensity_per_count; }

std::string_view ArmFaultText(uint16_t code) {
  switch (static_cast<ArmFault>(code)) {
    case ArmFault::kNone:
      return "no fault";
    case ArmFault::kTargetOutsideLimits:
      return "target outside the arm's limits";
    case ArmFault::kNotHomed:
      return "move before homing";
    case ArmFault::kEmergencyStopped:
      return "command while emergency-stopped";
    case ArmFault::kUnknownCommand:
      return "unknown command";
  }
  return "unknown fault code";
}

// --- options ------------------------------------------------------------------------------------

Status ModbusArmOptions::Validate() const {
  Check check;
  check.That(driver == "modbus-tcp" || driver == "modbus-rtu", "driver",
             "must be modbus-tcp or modbus-rtu");
  if (transport() == ModbusTransport::kTcp) {
    check.NotEmpty("host", host).InRange("port", port, 1, 65535);
  } else {
    check.NotEmpty("device", device)
        .Positive("baud", baud)
        .That(parity == "N" || parity == "E" || parity == "O", "parity", "must be N, E or O")
        .InRange("data_bits", data_bits, 5, 8)
        .InRange("stop_bits", stop_bits, 1, 2);
  }
  return check.Nested("limits", limits.Validate())
      .Positive("response_timeout_ms", response_timeout_ms)
      .Positive("byte_timeout_ms", byte_timeout_ms)
      .Positive("poll_interval_ms", poll_interval_ms)
      .Positive("position_tolerance_deg", position_tolerance_deg)
      .InRange("attempts", attempts, 1, 100)
      .InRange("reconnect_after_errors", reconnect_after_errors, 1, 100)
      .Positive("backoff_initial_ms", backoff_initial_ms)
      .AtLeast("backoff_max_ms", backoff_max_ms, backoff_initial_ms)
      .Done();
}

Result<ModbusArmOptions> ReadModbusArmOptions(const ConfigNode& section) {
  TOILE_ASSIGN_OR_RETURN(ModbusArmOptions options, ReadConfig<ModbusArmOptions>(section));
  if (!options.register_map.empty())
    options.register_map = section.PathFrom(options.register_map).string();
  return options;
}

// --- the driver ---------------------------------------------------------------------------------

struct ModbusLightArm::Raw {
  uint16_t status = 0, azimuth = 0, elevation = 0, accepted = 0, fault = 0;
  bool Bit(int bit) const { return (status >> bit) & 1; }
};

ModbusLightArm::ModbusLightArm(ModbusArmOptions options, ArmRegisterMap map)
    : options_(std::move(options)), map_(map) {}

ModbusLightArm::~ModbusLightArm() {
  std::lock_guard lock(mutex_);
  DisconnectLocked();
  if (ctx_) modbus_free(ctx_);
}

std::string ModbusLightArm::Describe() const { return Identity().Describe("light arm"); }

DeviceIdentity ModbusLightArm::Identity() const {
  const bool tcp = options_.transport() == ModbusTransport::kTcp;
  return {options_.driver, "", fmt::format("unit {}", map_.unit_id), "",
          tcp ? fmt::format("{}:{}", options_.host, options_.port) : options_.device};
}

Result<std::unique_ptr<ModbusLightArm>> ModbusLightArm::Open(ModbusArmOptions options,
                                                             ArmRegisterMap map) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(map.Validate());
  std::unique_ptr<ModbusLightArm> arm(new ModbusLightArm(std::move(options), map));
  std::lock_guard lock(arm->mutex_);
  TOILE_RETURN_IF_ERROR(arm->ConnectLocked(false));
  auto raw = arm->ReadInputs(arm->options_.attempts);
  if (!raw) return std::unexpected(raw.error());
  arm->sequence_ = raw->accepted;
  Logger("drivers.modbus")
      ->info("{}: connected; status {:#06x}, at ({:.2f}, {:.2f}) deg", arm->Describe(), raw->status,
             arm->map_.AngleDegrees(raw->azimuth), arm->map_.AngleDegrees(raw->elevation));
  return arm;
}

Status ModbusLightArm::ConnectLocked(bool counted) {
  SleepMilliseconds(backoff_ms_);
  const bool tcp = options_.transport() == ModbusTransport::kTcp;
  if (!ctx_) {
    ctx_ = tcp ? modbus_new_tcp(options_.host.c_str(), options_.port)
               : modbus_new_rtu(options_.device.c_str(), options_.baud, options_.parity[0],
                                options_.data_bits, options_.stop_bits);
    if (!ctx_) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}: libmodbus refused the connection settings: {}", Describe(),
                       modbus_strerror(errno));
    }
    modbus_set_slave(ctx_, map_.unit_id);
    modbus_set_error_recovery(ctx_, MODBUS_ERROR_RECOVERY_NONE);
    SetTimeout(ctx_, TimeoutKind::kResponse, options_.response_timeout_ms);
    SetTimeout(ctx_, TimeoutKind::kByte, options_.byte_timeout_ms);
  }
  if (modbus_connect(ctx_) == -1) {
    const int e = errno;
    backoff_ms_ = std::clamp(backoff_ms_ * 2, options_.backoff_initial_ms, options_.backoff_max_ms);
    const ErrorCode code = e == EACCES ? ErrorCode::kPermission : ErrorCode::kDisconnected;
    const std::string hint =
        tcp ? "check that the arm controller is powered and on the network, and the host and port "
              "in the config"
            : (e == EACCES
                   ? "add the user to the 'dialout' group (or install etc/udev/70-toile.rules)"
                   : "check that the serial adapter is plugged in and the device path (prefer "
                     "/dev/serial/by-id/...)");
    return MakeError(code, "{}: cannot connect: {}; {}", Describe(), modbus_strerror(e), hint);
  }
  if (counted) ++stats_.reconnects;
  connected_ = true;
  return Ok();
}

void ModbusLightArm::DisconnectLocked() {
  if (ctx_ && connected_) modbus_close(ctx_);
  if (connected_)
    backoff_ms_ = std::clamp(backoff_ms_ * 2, options_.backoff_initial_ms, options_.backoff_max_ms);
  connected_ = false;
}

template <typename F>
Status ModbusLightArm::Request(std::string_view what, F&& exchange, int attempts) {
  std::string last = "not attempted";
  for (int attempt = 1; attempt <= attempts; ++attempt) {
    if (attempt > 1) ++stats_.retries;
    if (!connected_) {
      Status connected = ConnectLocked(true);
      if (!connected) {
        last = connected.error().message();
        continue;
      }
    }
    ++stats_.requests;
    errno = 0;
    if (exchange(ctx_) != -1) {
      consecutive_errors_ = 0;
      backoff_ms_ = 0;
      return Ok();
    }
    const int e = errno;
    last = modbus_strerror(e);
    if (IsMapException(e)) {
      return MakeError(
          ErrorCode::kInvalidArgument, "{}: {} refused by the arm ({}): check the register map{}",
          Describe(), what, last,
          options_.register_map.empty() ? "" : fmt::format(" {}", options_.register_map));
    }
    ++consecutive_errors_;
    if (IsTransientException(e)) {
      ++stats_.exceptions;
      SleepMilliseconds(options_.poll_interval_ms);
    } else if (IsConnectionError(e)) {
      ++stats_.connection_errors;
      DisconnectLocked();
    } else {
      // No reply in time, or one that did not check out: let any late reply arrive, then drop it.
      ++stats_.timeouts;
      SleepMilliseconds(options_.response_timeout_ms);
      modbus_flush(ctx_);
    }
    if (connected_ && consecutive_errors_ >= options_.reconnect_after_errors) DisconnectLocked();
  }
  return MakeError(ErrorCode::kDisconnected,
                   "{}: {} failed after {} attempts (last: {}); check the arm's power, cabling "
                   "and unit id",
                   Describe(), what, attempts, last);
}

Status ModbusLightArm::WriteHolding(std::string_view what,
                                    const std::vector<std::pair<int, uint16_t>>& values,
                                    int attempts) {
  // The command register goes last, so the arm sees its arguments before it acts.
  auto runs = ContiguousRuns(values);
  std::stable_partition(runs.begin(), runs.end(), [&](const RegisterRun& run) {
    return !(map_.holding.command >= run.start &&
             map_.holding.command < run.start + static_cast<int>(run.values.size()));
  });
  for (const auto& run : runs) {
    TOILE_RETURN_IF_ERROR(Request(
        what,
        [&](modbus_t* ctx) {
          return run.values.size() == 1
                     ? modbus_write_register(ctx, run.start, run.values[0])
                     : modbus_write_registers(ctx, run.start, static_cast<int>(run.values.size()),
                                              run.values.data());
        },
        attempts));
  }
  return Ok();
}

Result<ModbusLightArm::Raw> ModbusLightArm::ReadInputs(int attempts) {
  const auto& in = map_.input;
  std::vector<std::pair<int, uint16_t>> slots = {{in.status, 0},
                                                 {in.azimuth, 0},
                                                 {in.elevation, 0},
                                                 {in.accepted_sequence, 0},
                                                 {in.fault_code, 0}};
  auto runs = ContiguousRuns(slots);
  for (auto& run : runs) {
    TOILE_RETURN_IF_ERROR(Request(
        "reading the status",
        [&](modbus_t* ctx) {
          return modbus_read_input_registers(ctx, run.start, static_cast<int>(run.values.size()),
                                             run.values.data());
        },
        attempts));
  }
  auto value = [&](int address) { return RunValue(runs, address); };
  return Raw{value(in.status), value(in.azimuth), value(in.elevation), value(in.accepted_sequence),
             value(in.fault_code)};
}

ArmStatus ModbusLightArm::ToStatus(const Raw& raw) const {
  const auto& b = map_.status_bits;
  ArmStatus status;
  status.position = {map_.AngleDegrees(raw.azimuth), map_.AngleDegrees(raw.elevation)};
  status.busy = raw.Bit(b.busy);
  status.homed = raw.Bit(b.homed);
  status.fault = raw.Bit(b.fault);
  status.emergency_stopped = raw.Bit(b.emergency_stop);
  status.lamp_on = raw.Bit(b.lamp);
  status.lamp_intensity = lamp_intensity_;
  return status;
}

Status ModbusLightArm::Command(std::string_view what, int code,
                               const std::vector<std::pair<int, uint16_t>>& extra, int attempts) {
  uint16_t sequence = static_cast<uint16_t>(sequence_ + 1);
  if (sequence == 0) sequence = 1;  // 0 is what a freshly powered arm reports as taken
  sequence_ = sequence;
  std::vector<std::pair<int, uint16_t>> values = extra;
  values.emplace_back(map_.holding.command_sequence, sequence);
  values.emplace_back(map_.holding.command, static_cast<uint16_t>(code));
  Status last = Ok();
  for (int attempt = 1; attempt <= attempts; ++attempt) {
    last = WriteHolding(what, values, 1);
    if (last) return Ok();
    if (last.error().code() == ErrorCode::kInvalidArgument) return last;
    // The reply was lost or refused: the arm may have taken the command all the same.
    auto raw = ReadInputs(attempts);
    if (raw && raw->accepted == sequence) {
      ++stats_.duplicates_avoided;
      return Ok();
    }
  }
  return last;
}

Status ModbusLightArm::WaitUntil(std::string_view what, const ArmPosition* target,
                                 Milliseconds timeout, const std::stop_token& stop) {
  const auto deadline = SteadyClock::now() + timeout;
  for (;;) {
    Result<Raw> raw = [&] {
      std::lock_guard lock(mutex_);
      return ReadInputs(options_.attempts);
    }();
    if (!raw)
      return std::unexpected(
          raw.error().WithContext(fmt::format("{}: waiting for {}", Describe(), what)));
    const ArmStatus status = ToStatus(*raw);
    if (status.emergency_stopped) {
      return MakeError(ErrorCode::kDevice, "{}: emergency stop during {}", Describe(), what);
    }
    if (raw->accepted != sequence_) {
      return MakeError(ErrorCode::kDevice, "{}: during {} the arm took command #{} from elsewhere",
                       Describe(), what, raw->accepted);
    }
    if (status.fault) {
      return MakeError(ErrorCode::kDevice,
                       "{}: {} refused: {} (fault {}); clear it with ClearFault", Describe(), what,
                       ArmFaultText(raw->fault), raw->fault);
    }
    const bool arrived =
        target ? std::abs(status.position.azimuth_deg - target->azimuth_deg) <=
                         options_.position_tolerance_deg &&
                     std::abs(status.position.elevation_deg - target->elevation_deg) <=
                         options_.position_tolerance_deg
               : status.homed;
    if (!status.busy && arrived) return Ok();
    if (stop.stop_requested()) {
      (void)Stop();
      return std::unexpected(CancelledError(Describe(), what));
    }
    if (SteadyClock::now() >= deadline) {
      (void)Stop();
      return std::unexpected(TimeoutError(Describe(), what, timeout));
    }
    SleepMilliseconds(options_.poll_interval_ms);
  }
}

Status ModbusLightArm::Home(Milliseconds timeout, std::stop_token stop) {
  {
    std::lock_guard lock(mutex_);
    TOILE_RETURN_IF_ERROR(Command("homing", map_.commands.home, {}, options_.attempts));
  }
  return WaitUntil("homing", nullptr, timeout, stop);
}

Status ModbusLightArm::MoveTo(const ArmPosition& target, Milliseconds timeout,
                              std::stop_token stop) {
  if (Status inside = options_.limits.Contains(target); !inside) {
    return std::unexpected(inside.error().WithContext(Describe()));
  }
  const std::string what =
      fmt::format("the move to ({:.2f}, {:.2f}) deg", target.azimuth_deg, target.elevation_deg);
  {
    std::lock_guard lock(mutex_);
    TOILE_ASSIGN_OR_RETURN(uint16_t azimuth, map_.AngleCounts(target.azimuth_deg));
    TOILE_ASSIGN_OR_RETURN(uint16_t elevation, map_.AngleCounts(target.elevation_deg));
    TOILE_ASSIGN_OR_RETURN(Raw raw, ReadInputs(options_.attempts));
    const ArmStatus status = ToStatus(raw);
    if (status.emergency_stopped) {
      return MakeError(ErrorCode::kBusy,
                       "{}: {} refused: the arm is emergency-stopped; release the stop and call "
                       "ClearEmergencyStop",
                       Describe(), what);
    }
    if (status.fault) {
      return MakeError(ErrorCode::kDevice,
                       "{}: {} refused: the arm reports fault {} ({}); clear it first", Describe(),
                       what, raw.fault, ArmFaultText(raw.fault));
    }
    if (!status.homed) {
      return MakeError(ErrorCode::kDevice, "{}: {} refused: the arm is not homed; home it first",
                       Describe(), what);
    }
    TOILE_RETURN_IF_ERROR(Command(
        what, map_.commands.move,
        {{map_.holding.target_azimuth, azimuth}, {map_.holding.target_elevation, elevation}},
        options_.attempts));
  }
  return WaitUntil(what, &target, timeout, stop);
}

Result<ArmStatus> ModbusLightArm::GetStatus() {
  std::lock_guard lock(mutex_);
  TOILE_ASSIGN_OR_RETURN(Raw raw, ReadInputs(options_.attempts));
  uint16_t intensity = 0;
  TOILE_RETURN_IF_ERROR(Request(
      "reading the lamp intensity",
      [&](modbus_t* ctx) {
        return modbus_read_registers(ctx, map_.holding.lamp_intensity, 1, &intensity);
      },
      options_.attempts));
  lamp_intensity_ = map_.Intensity(intensity);
  return ToStatus(raw);
}

Status ModbusLightArm::SetLamp(bool on, double intensity) {
  TOILE_ASSIGN_OR_RETURN(uint16_t counts, map_.IntensityCounts(intensity));
  std::lock_guard lock(mutex_);
  TOILE_RETURN_IF_ERROR(
      WriteHolding("setting the lamp",
                   {{map_.holding.lamp_intensity, counts}, {map_.holding.lamp_on, on ? 1 : 0}},
                   options_.attempts));
  lamp_intensity_ = map_.Intensity(counts);
  return Ok();
}

Status ModbusLightArm::Stop() {
  std::lock_guard lock(mutex_);
  return Command("stop", map_.commands.stop, {}, options_.attempts);
}

Status ModbusLightArm::EmergencyStop() {
  std::lock_guard lock(mutex_);
  // Bounded: two tries, so an absent arm answers within about two response timeouts.
  return Command("emergency stop", map_.commands.emergency_stop, {}, 2);
}

Status ModbusLightArm::ClearEmergencyStop() {
  std::lock_guard lock(mutex_);
  return Command("clearing the emergency stop", map_.commands.clear_emergency_stop, {},
                 options_.attempts);
}

Status ModbusLightArm::ClearFault() {
  std::lock_guard lock(mutex_);
  return Command("clearing the fault", map_.commands.clear_fault, {}, options_.attempts);
}

Status ModbusLightArm::CheckHealth() {
  std::lock_guard lock(mutex_);
  auto raw = ReadInputs(1);
  if (!raw) return MakeError(ErrorCode::kDisconnected, "{}", raw.error().message());
  return Ok();
}

Status ModbusLightArm::Reconnect(Milliseconds timeout, std::stop_token stop) {
  const auto deadline = SteadyClock::now() + timeout;
  std::string last;
  while (SteadyClock::now() < deadline) {
    if (stop.stop_requested()) return std::unexpected(CancelledError(Describe(), "reconnecting"));
    std::lock_guard lock(mutex_);
    DisconnectLocked();
    Status connected = ConnectLocked(true);
    if (connected) {
      auto raw = ReadInputs(1);
      if (raw) {
        sequence_ = raw->accepted;
        return Ok();
      }
      last = raw.error().message();
    } else {
      last = connected.error().message();
    }
  }
  return MakeError(ErrorCode::kDisconnected, "{}: still absent after {} ms ({})", Describe(),
                   timeout.count(), last);
}

ModbusArmStats ModbusLightArm::Stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

Status RegisterModbusArmDrivers(DeviceRegistry& registry) {
  // The options and the register map they name.
  struct Read {
    ModbusArmOptions options;
    ArmRegisterMap map;
  };
  auto read = [](const ConfigNode& section) -> Result<Read> {
    Read r;
    TOILE_ASSIGN_OR_RETURN(r.options, ReadModbusArmOptions(section));
    if (!r.options.register_map.empty()) {
      TOILE_ASSIGN_OR_RETURN(r.map, LoadConfigFile<ArmRegisterMap>(r.options.register_map));
    }
    return r;
  };
  auto factory = [read](const ConfigNode& section) -> Result<std::unique_ptr<LightArm>> {
    TOILE_ASSIGN_OR_RETURN(Read r, read(section));
    TOILE_ASSIGN_OR_RETURN(auto arm, ModbusLightArm::Open(std::move(r.options), r.map));
    return std::unique_ptr<LightArm>(std::move(arm));
  };
  TOILE_RETURN_IF_ERROR(registry.RegisterLightArm(
      "modbus-tcp", "light arm over Modbus TCP (libmodbus)", factory, CheckByReading(read)));
  return registry.RegisterLightArm("modbus-rtu",
                                   "light arm over Modbus RTU on a serial line (libmodbus)",
                                   factory, CheckByReading(read));
}

}  // namespace toile::drivers
