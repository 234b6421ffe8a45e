// The Modbus light arm (libmodbus, TCP or RTU) and its register map (docs/register-map.md,
// etc/arm-registers.yaml). Registered as "modbus-tcp" and "modbus-rtu":
//
//   arm: {driver: modbus-tcp, host: 192.168.10.20, port: 502, register_map: arm-registers.yaml,
//         limits: {elevation_min_deg: 5}}
//   arm: {driver: modbus-rtu, device: /dev/serial/by-id/usb-FTDI-if00, baud: 19200, parity: E}
//
// Every command carries a sequence number the arm acts on once, so a request repeated after a
// lost reply never moves the arm twice. libmodbus' own error recovery is off: after a timeout
// the driver drains the line; after repeated errors or a dropped connection it reconnects with
// backoff, and counts it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toile/drivers/registry.h"

namespace toile::drivers {

// Where the arm keeps each quantity. Angles and intensity are signed 16-bit counts times a scale.
struct ArmRegisterMap {
  int unit_id = 1;
  double angle_deg_per_count = 0.01;
  double intensity_per_count = 0.001;

  struct Holding {  // read/write (function codes 3, 6, 16)
    int target_azimuth = 0;
    int target_elevation = 1;
    int command_sequence = 2;  // the arm acts on a command when this differs from the last it took
    int command = 3;           // writing it issues the command
    int lamp_on = 4;           // 0 or 1
    int lamp_intensity = 5;
    template <typename V>
    void Fields(V& v) {
      v("target_azimuth", target_azimuth);
      v("target_elevation", target_elevation);
      v("command_sequence", command_sequence);
      v("command", command);
      v("lamp_on", lamp_on);
      v("lamp_intensity", lamp_intensity);
    }
  } holding;

  struct Input {  // read-only (function code 4)
    int status = 0;
    int azimuth = 1;
    int elevation = 2;
    int accepted_sequence = 3;  // the sequence number of the last command the arm took
    int fault_code = 4;
    template <typename V>
    void Fields(V& v) {
      v("status", status);
      v("azimuth", azimuth);
      v("elevation", elevation);
      v("accepted_sequence", accepted_sequence);
      v("fault_code", fault_code);
    }
  } input;

  struct StatusBits {  // bit numbers in the status register
    int busy = 0;
    int homed = 1;
    int fault = 2;
    int emergency_stop = 3;
    int lamp = 4;
    template <typename V>
    void Fields(V& v) {
      v("busy", busy);
      v("homed", homed);
      v("fault", fault);
      v("emergency_stop", emergency_stop);
      v("lamp", lamp);
    }
  } status_bits;

  struct Commands {  // values written to the command register
    int move = 1;
    int stop = 2;
    int home = 3;
    int emergency_stop = 4;
    int clear_emergency_stop = 5;
    int clear_fault = 6;
    template <typename V>
    void Fields(V& v) {
      v("move", move);
      v("stop", stop);
      v("home", home);
      v("emergency_stop", emergency_stop);
      v("clear_emergency_stop", clear_emergency_stop);
      v("clear_fault", clear_fault);
    }
  } commands;

  template <typename V>
  void Fields(V& v) {
    v("unit_id", unit_id);
    v("angle_deg_per_count", angle_deg_per_count);
    v("intensity_per_count", intensity_per_count);
    v("holding", holding);
    v("input", input);
    v("status_bits", status_bits);
    v("commands", commands);
  }
  Status Validate() const;

  // Counts <-> engineering units; kInvalidArgument, naming the value, when an angle does not
  // fit a 16-bit register or an intensity is outside [0, 1].
  Result<uint16_t> AngleCounts(double degrees) const;
  double AngleDegrees(uint16_t counts) const;
  Result<uint16_t> IntensityCounts(double intensity) const;
  double Intensity(uint16_t counts) const;
};

// The arm's fault codes (input register fault_code).
enum class ArmFault : uint16_t {
  kNone = 0,
  kTargetOutsideLimits = 1,
  kNotHomed = 2,
  kEmergencyStopped = 3,
  kUnknownCommand = 4,
};
std::string_view ArmFaultText(uint16_t code);

enum class ModbusTransport { kTcp, kRtu };

struct ModbusArmOptions {
  std::string driver;              // modbus-tcp or modbus-rtu
  std::string host = "127.0.0.1";  // TCP
  int port = 502;
  std::string device;  // RTU: the serial port
  int baud = 19200;
  std::string parity = "N";  // N, E or O
  int data_bits = 8;
  int stop_bits = 1;
  std::string register_map;  // a YAML file (relative: to the config file); empty: the defaults
  ArmLimits limits;
  double response_timeout_ms = 200;
  double byte_timeout_ms = 50;
  double poll_interval_ms = 20;  // status polling while a move runs
  double position_tolerance_deg = 0.05;
  int attempts = 4;                // tries of one request before it is reported failed
  int reconnect_after_errors = 3;  // consecutive errors before the connection is rebuilt
  double backoff_initial_ms = 20;
  double backoff_max_ms = 2000;

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v("host", host);
    v("port", port);
    v("device", device);
    v("baud", baud);
    v("parity", parity);
    v("data_bits", data_bits);
    v("stop_bits", stop_bits);
    v("register_map", register_map);
    v("limits", limits);
    v("response_timeout_ms", response_timeout_ms);
    v("byte_timeout_ms", byte_timeout_ms);
    v("poll_interval_ms", poll_interval_ms);
    v("position_tolerance_deg", position_tolerance_deg);
    v("attempts", attempts);
    v("reconnect_after_errors", reconnect_after_errors);
    v("backoff_initial_ms", backoff_initial_ms);
    v("backoff_max_ms", backoff_max_ms);
  }
  Status Validate() const;
  ModbusTransport transport() const {
    return driver == "modbus-rtu" ? ModbusTransport::kRtu : ModbusTransport::kTcp;
  }
};

Result<ModbusArmOptions> ReadModbusArmOptions(const ConfigNode& section);

// Registers "modbus-tcp" and "modbus-rtu" light arms.
Status RegisterModbusArmDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
