// The light arm interface: a lamp carried over the hemisphere above the canvas.
// Implementations: sim, modbus-tcp and modbus-rtu (libmodbus), replay.
#pragma once

#include "toile/drivers/device.h"

namespace toile::drivers {

struct ArmPosition {
  double azimuth_deg = 0;
  double elevation_deg = 90;

  template <typename V>
  void Fields(V& v) {
    v("azimuth_deg", azimuth_deg);
    v("elevation_deg", elevation_deg);
  }
};

struct ArmLimits {
  double azimuth_min_deg = -180, azimuth_max_deg = 180;
  double elevation_min_deg = 0, elevation_max_deg = 90;

  template <typename V>
  void Fields(V& v) {
    v("azimuth_min_deg", azimuth_min_deg);
    v("azimuth_max_deg", azimuth_max_deg);
    v("elevation_min_deg", elevation_min_deg);
    v("elevation_max_deg", elevation_max_deg);
  }
  Status Validate() const;
  // kInvalidArgument naming the axis and the limit when `target` is outside.
  Status Contains(const ArmPosition& target) const;
};

struct ArmStatus {
  ArmPosition position;
  bool busy = false;
  bool homed = false;
  bool fault = false;
  bool emergency_stopped = false;
  bool lamp_on = false;
  double lamp_intensity = 0;  // 0..1
};

class LightArm : public Device {
 public:
  virtual ArmLimits Limits() const = 0;
  virtual Status Home(Milliseconds timeout, std::stop_token stop = {}) = 0;
  // Checks the limits, sends the move, and returns once the arm reports it has settled;
  // kTimeout when it has not by `timeout` (the arm is then stopped).
  virtual Status MoveTo(const ArmPosition& target, Milliseconds timeout,
                        std::stop_token stop = {}) = 0;
  virtual Result<ArmStatus> GetStatus() = 0;
  virtual Status SetLamp(bool on, double intensity) = 0;
  // Stops motion where it is.
  virtual Status Stop() = 0;
  // Stops motion and turns the lamp off at once; never blocks for long. Further moves are
  // refused until ClearEmergencyStop.
  virtual Status EmergencyStop() = 0;
  virtual Status ClearEmergencyStop() = 0;
};

}  // namespace toile::drivers
