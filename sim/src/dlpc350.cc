#include "dlpc350.h"

#include "toile/core/log.h"

namespace toile::sim {
namespace {

using drivers::Dlpc350Command;
using drivers::Dlpc350Packet;
using drivers::Dlpc350Validation;
using drivers::HidReport;

uint32_t U32(const std::vector<uint8_t>& p, size_t at) {
  return p[at] | (p[at + 1] << 8) | (p[at + 2] << 16) | (uint32_t(p[at + 3]) << 24);
}

// The shortest exposure the DLPC350 allows for each bit depth, in microseconds.
constexpr uint32_t kMinExposureUs[9] = {0, 235, 700, 1570, 1700, 2000, 2500, 4500, 8333};

}  // namespace

Status EmulatedDlpc350::Write(const HidReport& report, drivers::Milliseconds) {
  std::lock_guard lock(mutex_);
  if (!present_) return MakeError(ErrorCode::kDisconnected, "{}: the device is gone", Describe());
  pending_.push_back(report);
  if (static_cast<int>(pending_.size()) < drivers::Dlpc350ReportCount(pending_.front()))
    return Ok();
  auto request = drivers::DecodeDlpc350(pending_, false);
  pending_.clear();
  if (!request) {
    violations_.push_back(request.error().message());
    return Ok();  // garbage gets no reply: the host times out
  }
  commands_.push_back(request->command);
  const Dlpc350Packet reply = Handle(*request);
  if (request->reply || reply.nack) {
    for (const auto& r : drivers::EncodeDlpc350(reply, true)) replies_.push_back(r);
  }
  return Ok();
}

Result<HidReport> EmulatedDlpc350::Read(drivers::Milliseconds timeout) {
  std::lock_guard lock(mutex_);
  if (!present_) return MakeError(ErrorCode::kDisconnected, "{}: the device is gone", Describe());
  if (replies_.empty())
    return std::unexpected(drivers::TimeoutError(Describe(), "USB read", timeout));
  HidReport r = replies_.front();
  replies_.pop_front();
  return r;
}

bool EmulatedDlpc350::Refuse(const Dlpc350Packet& request, std::string why) {
  violations_.push_back(fmt::format("{}: {}", drivers::Dlpc350CommandName(request.command), why));
  Logger("sim")->warn("{}: NACK to {}: {}", Describe(),
                      drivers::Dlpc350CommandName(request.command), why);
  return true;
}

uint8_t EmulatedDlpc350::Validate() const {
  const State& s = state_;
  uint8_t status = 0;
  if (s.exposure_us == 0 || s.period_us == 0 || s.exposure_us > s.period_us)
    status |= Dlpc350Validation::kExposureOrPeriod;
  if (s.exposure_us != s.period_us && s.period_us - s.exposure_us < 230)
    status |= Dlpc350Validation::kExposureDifference;
  if (s.lut_entries < 1 || s.lut_entries > static_cast<int>(s.pattern_lut.size())) {
    status |= Dlpc350Validation::kPatternNumber;
  }
  for (int i = 0; i < std::min<int>(s.lut_entries, s.pattern_lut.size()); ++i) {
    const auto e = drivers::Dlpc350LutEntry::Decode(s.pattern_lut[i]);
    if (e.bit_depth < 1 || e.bit_depth > 8 || e.pattern >= 24 / e.bit_depth)
      status |= Dlpc350Validation::kPatternNumber;
    else if (s.exposure_us < kMinExposureUs[e.bit_depth])
      status |= Dlpc350Validation::kExposureOrPeriod;
  }
  if (s.source == 3 && static_cast<int>(s.image_lut.size()) < s.images)
    status |= Dlpc350Validation::kPatternNumber;
  return status;
}

// One case per DLPC350 command the driver may send, as TI's programmer's guide defines its
// payload, reply and refusals. Kept as one switch (longer than most functions here) because it
// reads as the guide's command table: each case is a few lines on the one state.
Dlpc350Packet EmulatedDlpc350::Handle(const Dlpc350Packet& request) {
  Dlpc350Packet reply{request.read, false, false, request.sequence, request.command, {}};
  const auto& p = request.payload;
  auto nack = [&](std::string why) {
    Refuse(request, std::move(why));
    reply.nack = true;
    return reply;
  };
  auto size = [&](size_t n) { return p.size() == n; };
  const auto command = static_cast<Dlpc350Command>(request.command);
  const bool configures =
      command == Dlpc350Command::kDisplayMode || command == Dlpc350Command::kPatternSource ||
      command == Dlpc350Command::kPatternTriggerMode ||
      command == Dlpc350Command::kExposurePeriod || command == Dlpc350Command::kPatternConfig ||
      command == Dlpc350Command::kMailboxControl || command == Dlpc350Command::kMailboxAddress ||
      command == Dlpc350Command::kMailboxData || command == Dlpc350Command::kTrigOut1;
  if (!request.read && configures) {
    if (state_.running) return nack("changed while the pattern sequence runs: stop it first");
    state_.validated = false;
  }
  if (request.read) {
    switch (command) {
      case Dlpc350Command::kMainStatus:
      case Dlpc350Command::kHardwareStatus:
      case Dlpc350Command::kSystemStatus:
        reply.payload = {static_cast<uint8_t>(0x01 | (state_.running ? 0x04 : 0))};
        return reply;
      case Dlpc350Command::kLutValidate:
        if (busy_polls_left_ > 0) {
          --busy_polls_left_;
          reply.payload = {Dlpc350Validation::kBusy};
        } else {
          reply.payload = {state_.validation};
        }
        return reply;
      case Dlpc350Command::kPower:
        reply.payload = {static_cast<uint8_t>(state_.standby)};
        return reply;
      case Dlpc350Command::kDisplayMode:
        reply.payload = {static_cast<uint8_t>(state_.pattern_mode)};
        return reply;
      case Dlpc350Command::kPatternStartStop:
        reply.payload = {static_cast<uint8_t>(state_.running ? 2 : 0)};
        return reply;
      default:
        return nack("not readable here");
    }
  }
  switch (command) {
    case Dlpc350Command::kPower:
      if (!size(1) || p[0] > 1) return nack("payload must be 1 byte: 0 normal, 1 standby");
      state_.standby = p[0] == 1;
      return reply;
    case Dlpc350Command::kDisplayMode:
      if (!size(1) || p[0] > 1) return nack("payload must be 1 byte: 0 video, 1 pattern sequence");
      if (state_.standby) return nack("in standby");
      state_.pattern_mode = p[0] == 1;
      return reply;
    case Dlpc350Command::kPatternSource:
      if (!size(1) || (p[0] != 0 && p[0] != 3))
        return nack("payload must be 1 byte: 0 video port, 3 flash");
      state_.source = p[0];
      return reply;
    case Dlpc350Command::kPatternTriggerMode:
      if (!size(1) || p[0] > 4) return nack("payload must be 1 byte, 0..4");
      if (state_.source == 0 && p[0] != 0) return nack("the video port runs on VSYNC (mode 0)");
      state_.trigger_mode = p[0];
      return reply;
    case Dlpc350Command::kExposurePeriod:
      if (!size(8)) return nack("payload must be 8 bytes: exposure and period, microseconds");
      state_.exposure_us = U32(p, 0);
      state_.period_us = U32(p, 4);
      return reply;
    case Dlpc350Command::kPatternConfig:
      if (!size(4)) return nack("payload must be 4 bytes");
      state_.lut_entries = p[0] + 1;
      state_.repeat = p[1] != 0;
      state_.images = p[3] + 1;
      return reply;
    case Dlpc350Command::kTrigOut1:
      if (!size(3) || p[0] > 1)
        return nack("payload must be 3 bytes: invert, rising delay, falling delay");
      state_.trig_out1 = p;
      return reply;
    case Dlpc350Command::kMailboxControl:
      if (!size(1) || p[0] > 3)
        return nack("payload must be 1 byte: 0 close, 1 image LUT, 2 pattern LUT");
      mailbox_ = p[0];
      mailbox_address_ = 0;
      if (p[0] == 1) state_.image_lut.clear();
      if (p[0] == 2) state_.pattern_lut.clear();
      return reply;
    case Dlpc350Command::kMailboxAddress:
      if (!size(1) || mailbox_ == 0) return nack("no mailbox open");
      mailbox_address_ = p[0];
      return reply;
    case Dlpc350Command::kMailboxData:
      if (mailbox_ == 0) return nack("no mailbox open");
      if (mailbox_ == 2) {
        if (p.empty() || p.size() % 3) return nack("pattern LUT data comes in 3-byte entries");
        for (size_t i = 0; i < p.size(); i += 3) {
          const size_t at = mailbox_address_ + i / 3;
          if (state_.pattern_lut.size() <= at) state_.pattern_lut.resize(at + 1);
          state_.pattern_lut[at] = p[i] | (p[i + 1] << 8) | (p[i + 2] << 16);
        }
      } else {
        for (size_t i = 0; i < p.size(); ++i) {
          const size_t at = mailbox_address_ + i;
          if (state_.image_lut.size() <= at) state_.image_lut.resize(at + 1);
          state_.image_lut[at] = p[i];
        }
      }
      return reply;
    case Dlpc350Command::kLutValidate:
      if (state_.running) return nack("validation while the sequence runs");
      if (mailbox_ != 0) return nack("validation with a mailbox still open");
      state_.validation = Validate();
      state_.validated = state_.validation == 0;
      busy_polls_left_ = validation_polls_;
      return reply;
    case Dlpc350Command::kPatternStartStop:
      if (!size(1) || p[0] > 2) return nack("payload must be 1 byte: 0 stop, 1 pause, 2 start");
      if (p[0] == 2) {
        if (!state_.pattern_mode) return nack("start outside pattern-sequence mode");
        if (!state_.validated) return nack("start without a successful validation");
      }
      state_.running = p[0] == 2;
      return reply;
    default:
      return nack("unknown command");
  }
}

void EmulatedDlpc350::Unplug() {
  std::lock_guard lock(mutex_);
  present_ = false;
}

void EmulatedDlpc350::Replug() {
  std::lock_guard lock(mutex_);
  present_ = true;
  state_ = {};
  mailbox_ = 0;
  pending_.clear();
  replies_.clear();
}

EmulatedDlpc350::State EmulatedDlpc350::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

std::vector<std::string> EmulatedDlpc350::Violations() const {
  std::lock_guard lock(mutex_);
  return violations_;
}

std::vector<uint16_t> EmulatedDlpc350::Commands() const {
  std::lock_guard lock(mutex_);
  return commands_;
}

}  // namespace toile::sim
