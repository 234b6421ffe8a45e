// An emulated DLPC350 (the controller of TI's DLP LightCrafter 4500) behind the LightCrafter
// driver's HID transport. It decodes every report the driver sends, checks each command it
// receives (known command, payload size, read/write flags, values in range), keeps the
// controller's state (mode, source, trigger, timing, LUTs through the mailbox, validation,
// running), and enforces the programmer's guide: no change while the sequence runs, no start
// without a successful validation, exposure equal to the period or 230 us shorter, exposure
// long enough for the bit depth. A refused command gets a NACK and is recorded as a violation.
#pragma once

#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "toile/drivers/lightcrafter.h"

namespace toile::sim {

class EmulatedDlpc350 : public drivers::HidTransport {
 public:
  explicit EmulatedDlpc350(int validation_polls = 2) : validation_polls_(validation_polls) {}

  Status Write(const drivers::HidReport& report, drivers::Milliseconds timeout) override;
  Result<drivers::HidReport> Read(drivers::Milliseconds timeout) override;
  std::string Describe() const override { return "emulated DLPC350 (USB 0451:6401)"; }

  void Unplug();
  void Replug();  // powers up afresh: standby, video mode, empty LUTs

  struct State {
    bool standby = true;
    bool pattern_mode = false;
    int source = 3;        // 0 video port, 3 flash
    int trigger_mode = 0;  // 0 VSYNC
    uint32_t exposure_us = 0, period_us = 0;
    int lut_entries = 0;  // PAT_CONFIG: entries used
    bool repeat = false;
    int images = 0;
    std::vector<uint8_t> trig_out1;
    std::vector<uint32_t> pattern_lut;
    std::vector<uint8_t> image_lut;
    bool validated = false;
    uint8_t validation = 0;
    bool running = false;
  };
  State state() const;
  std::vector<std::string> Violations() const;
  std::vector<uint16_t> Commands() const;  // every command received, in order

 private:
  drivers::Dlpc350Packet Handle(const drivers::Dlpc350Packet& request);
  bool Refuse(const drivers::Dlpc350Packet& request, std::string why);
  uint8_t Validate() const;

  mutable std::mutex mutex_;
  int validation_polls_;
  bool present_ = true;
  std::vector<drivers::HidReport> pending_;
  std::deque<drivers::HidReport> replies_;
  State state_;
  int mailbox_ = 0;  // 0 closed, 1 image LUT, 2 pattern LUT
  int mailbox_address_ = 0;
  int busy_polls_left_ = 0;
  std::vector<std::string> violations_;
  std::vector<uint16_t> commands_;
};

}  // namespace toile::sim
