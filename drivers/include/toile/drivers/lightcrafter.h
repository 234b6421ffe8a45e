// TI DLP LightCrafter 4500 (DLPC350 controller): USB HID control, video-port input.
// Registered as "lightcrafter":
//
//   projector: {driver: lightcrafter, display: {monitor: HDMI-1}, frame_period_us: 16667}
//
// Toile sends each pattern over HDMI (the display projector, as grey: the DLPC350 takes the
// green channel) and runs the DLPC350 in pattern-sequence mode on its video port: one 8-bit
// pattern per video frame, triggered by VSYNC, with TRIG_OUT1 pulsing once per pattern for the
// camera's hardware trigger. The sequence is set up by TI's documented recipe (stop, LUT through
// the mailbox, pattern config, exposure and period, validate, start) and validated before start.
//
// Every USB exchange goes through HidTransport: libusb on a real rig, an emulated DLPC350
// (sim/src/dlpc350.h) in tests.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "toile/drivers/display_projector.h"
#include "toile/drivers/registry.h"

namespace toile::drivers {

using HidReport = std::array<uint8_t, 64>;

// 64-byte HID reports to and from the device.
class HidTransport {
 public:
  virtual ~HidTransport() = default;
  virtual Status Write(const HidReport& report, Milliseconds timeout) = 0;
  virtual Result<HidReport> Read(Milliseconds timeout) = 0;
  virtual std::string Describe() const = 0;  // "USB 0451:6401 bus 1 device 7"
};

constexpr uint16_t kLightCrafterVendor = 0x0451;
constexpr uint16_t kLightCrafterProduct = 0x6401;

// libusb: the device with `vendor`:`product` (and `serial`, if given), HID interface 0,
// interrupt endpoints 0x01 (out) and 0x81 (in). Errors name VID:PID and point to the udev rule.
Result<std::unique_ptr<HidTransport>> OpenUsbHid(uint16_t vendor, uint16_t product,
                                                 const std::string& serial = {});

// DLPC350 commands: CMD2 (high byte) and CMD3 (low byte).
enum class Dlpc350Command : uint16_t {
  kPower = 0x0200,
  kLutValidate = 0x1A1A,
  kDisplayMode = 0x1A1B,
  kHardwareStatus = 0x1A0A,
  kSystemStatus = 0x1A0B,
  kMainStatus = 0x1A0C,
  kTrigOut1 = 0x1A1D,
  kTrigOut2 = 0x1A1E,
  kPatternSource = 0x1A22,
  kPatternTriggerMode = 0x1A23,
  kPatternStartStop = 0x1A24,
  kExposurePeriod = 0x1A29,
  kPatternConfig = 0x1A31,
  kMailboxAddress = 0x1A32,
  kMailboxControl = 0x1A33,
  kMailboxData = 0x1A34,
};
std::string_view Dlpc350CommandName(uint16_t command);

// The DLPC350's USB packet: flags (bit 7 read, bit 6 reply wanted, bit 5 NACK in a reply),
// sequence, length (little-endian, payload + 2), CMD3, CMD2, payload; up to 512 bytes over
// several 64-byte reports.
struct Dlpc350Packet {
  bool read = false;
  bool reply = true;
  bool nack = false;
  uint8_t sequence = 0;
  uint16_t command = 0;
  std::vector<uint8_t> payload;
};
// A reply has no CMD bytes and its length counts its data only.
std::vector<HidReport> EncodeDlpc350(const Dlpc350Packet& packet, bool is_reply = false);
Result<Dlpc350Packet> DecodeDlpc350(std::span<const HidReport> reports, bool is_reply);
// How many reports a packet whose first report is `first` spans.
int Dlpc350ReportCount(const HidReport& first);

// One entry of the pattern look-up table (24 bits).
struct Dlpc350LutEntry {
  int trigger = 0;    // 0 internal/VSYNC, 1 external positive, 2 external negative, 3 no trigger
  int pattern = 0;    // 0..23: bit plane, or for 8-bit 0 = G, 1 = R, 2 = B
  int bit_depth = 8;  // 1..8
  int leds = 7;       // bit 0 red, 1 green, 2 blue
  bool invert = false;
  bool insert_black = false;
  bool buffer_swap = true;
  bool trig_out_previous = false;
  uint32_t Encode() const;
  static Dlpc350LutEntry Decode(uint32_t word);
};

// The DLPC350's validation status bits (PAT_LUT_VALIDATE read).
struct Dlpc350Validation {
  static constexpr uint8_t kExposureOrPeriod = 1 << 0;
  static constexpr uint8_t kPatternNumber = 1 << 1;
  static constexpr uint8_t kTriggerOutOverlap = 1 << 2;
  static constexpr uint8_t kBlackVector = 1 << 3;
  static constexpr uint8_t kExposureDifference = 1 << 4;
  static constexpr uint8_t kBusy = 1 << 7;
  static std::string Describe(uint8_t status);
};

// The command layer: writes acknowledged, reads answered, NACKs reported by command name.
class Dlpc350 {
 public:
  Dlpc350(std::unique_ptr<HidTransport> transport, Milliseconds timeout);
  Status Write(Dlpc350Command command, std::vector<uint8_t> payload);
  Result<std::vector<uint8_t>> Read(Dlpc350Command command, std::vector<uint8_t> payload = {});
  std::string Describe() const { return transport_->Describe(); }

 private:
  Result<Dlpc350Packet> Exchange(Dlpc350Packet packet);
  std::unique_ptr<HidTransport> transport_;
  Milliseconds timeout_;
  uint8_t sequence_ = 0;
};

struct LightCrafterOptions {
  std::string driver;
  std::string serial;               // USB serial number; empty: the only LightCrafter
  DisplayProjectorOptions display;  // the HDMI output feeding its video port
  double frame_period_us = 16667;   // the video frame period (60 Hz)
  double exposure_us = 16667;       // equal to the period, or at least 230 us shorter
  bool trigger_invert = false;      // TRIG_OUT1 polarity
  double trigger_rising_delay_us = 0;
  double trigger_falling_delay_us = 0;
  double usb_timeout_ms = 2000;
  double validate_timeout_ms = 3000;

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v("serial", serial);
    v("display", display);
    v("frame_period_us", frame_period_us);
    v("exposure_us", exposure_us);
    v("trigger_invert", trigger_invert);
    v("trigger_rising_delay_us", trigger_rising_delay_us);
    v("trigger_falling_delay_us", trigger_falling_delay_us);
    v("usb_timeout_ms", usb_timeout_ms);
    v("validate_timeout_ms", validate_timeout_ms);
  }
  Status Validate() const;
};

Result<LightCrafterOptions> ReadLightCrafterOptions(const ConfigNode& section);
Status RegisterLightCrafterDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
