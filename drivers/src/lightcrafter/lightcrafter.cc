#include "lightcrafter/lightcrafter.h"

#include <libusb.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

using SteadyClock = std::chrono::steady_clock;
constexpr size_t kMaxPacket = 512;
constexpr uint8_t kRead = 0x80, kReply = 0x40, kNack = 0x20;
constexpr int kValidatePollMs = 50;  // TI's tools poll the validation this often

void PutU32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

// TRIG_OUT1 edge delays: 107.2 ns steps from -20.05 us; 0xBB is no delay.
uint8_t TriggerDelayCode(double delay_us) {
  return static_cast<uint8_t>(std::clamp(std::lround((delay_us + 20.05) / 0.1072), 0L, 255L));
}

const char* kUdevHint =
    "install etc/udev/70-toile.rules (then unplug and plug the projector) or add the user to "
    "the 'plugdev' group";

class UsbHid final : public HidTransport {
 public:
  UsbHid(libusb_context* context, libusb_device_handle* handle, std::string where)
      : context_(context), handle_(handle), where_(std::move(where)) {}
  ~UsbHid() override {
    libusb_release_interface(handle_, 0);
    libusb_close(handle_);
    libusb_exit(context_);
  }
  Status Write(const HidReport& report, Milliseconds timeout) override {
    return Transfer(0x01, const_cast<uint8_t*>(report.data()), timeout, "write");
  }
  Result<HidReport> Read(Milliseconds timeout) override {
    HidReport report{};
    TOILE_RETURN_IF_ERROR(Transfer(0x81, report.data(), timeout, "read"));
    return report;
  }
  std::string Describe() const override { return where_; }

 private:
  Status Transfer(unsigned char endpoint, uint8_t* data, Milliseconds timeout,
                  std::string_view what) {
    int done = 0;
    const int rc = libusb_interrupt_transfer(handle_, endpoint, data, 64, &done,
                                             static_cast<unsigned>(timeout.count()));
    if (rc == 0 && done == 64) return Ok();
    if (rc == LIBUSB_ERROR_NO_DEVICE || rc == LIBUSB_ERROR_IO) {
      return MakeError(ErrorCode::kDisconnected,
                       "{}: the device is gone (USB {} failed: {}); check the cable", where_, what,
                       libusb_strerror(static_cast<libusb_error>(rc)));
    }
    if (rc == LIBUSB_ERROR_TIMEOUT)
      return std::unexpected(TimeoutError(where_, fmt::format("USB {}", what), timeout));
    return MakeError(ErrorCode::kDevice, "{}: USB {} failed: {} ({} of 64 bytes)", where_, what,
                     rc ? libusb_strerror(static_cast<libusb_error>(rc)) : "short transfer", done);
  }
  libusb_context* context_;
  libusb_device_handle* handle_;
  std::string where_;
};

}  // namespace

Result<std::unique_ptr<HidTransport>> OpenUsbHid(uint16_t vendor, uint16_t product,
                                                 const std::string& serial) {
  const std::string id = fmt::format("USB {:04x}:{:04x}", vendor, product);
  libusb_context* context = nullptr;
  if (int rc = libusb_init(&context); rc != 0) {
    return MakeError(ErrorCode::kDevice, "{}: libusb cannot start ({}); is /dev/bus/usb available?",
                     id, libusb_strerror(static_cast<libusb_error>(rc)));
  }
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(context, &list);
  libusb_device_handle* handle = nullptr;
  std::string where, refused;
  for (ssize_t i = 0; i < n && !handle; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != 0 || d.idVendor != vendor ||
        d.idProduct != product)
      continue;
    where = fmt::format("{} bus {} device {}", id, libusb_get_bus_number(list[i]),
                        libusb_get_device_address(list[i]));
    libusb_device_handle* h = nullptr;
    if (int rc = libusb_open(list[i], &h); rc != 0) {
      refused = rc == LIBUSB_ERROR_ACCESS ? "permission denied"
                                          : libusb_strerror(static_cast<libusb_error>(rc));
      continue;
    }
    if (!serial.empty()) {
      unsigned char text[128] = {};
      if (libusb_get_string_descriptor_ascii(h, d.iSerialNumber, text, sizeof text) <= 0 ||
          serial != reinterpret_cast<char*>(text)) {
        libusb_close(h);
        continue;
      }
    }
    handle = h;
  }
  if (list) libusb_free_device_list(list, 1);
  if (!handle) {
    libusb_exit(context);
    if (!refused.empty()) {
      return MakeError(refused == "permission denied" ? ErrorCode::kPermission : ErrorCode::kDevice,
                       "{}: cannot open it ({}); {}", where, refused, kUdevHint);
    }
    return MakeError(
        ErrorCode::kNotFound,
        "{} (TI DLP LightCrafter 4500{}) not found: check that the projector is "
        "powered and its USB cable plugged in (lsusb lists {:04x}:{:04x}); if it is listed, {}",
        id, serial.empty() ? "" : ", serial " + serial, vendor, product, kUdevHint);
  }
  libusb_set_auto_detach_kernel_driver(handle, 1);
  int rc = libusb_claim_interface(handle, 0);
  if (rc == LIBUSB_ERROR_OTHER || rc == LIBUSB_ERROR_NOT_SUPPORTED) {
    // No atomic detach-and-claim here: detach usbhid first, then claim.
    libusb_set_auto_detach_kernel_driver(handle, 0);
    if (libusb_kernel_driver_active(handle, 0) == 1) libusb_detach_kernel_driver(handle, 0);
    rc = libusb_claim_interface(handle, 0);
  }
  if (rc != 0) {
    libusb_close(handle);
    libusb_exit(context);
    return MakeError(rc == LIBUSB_ERROR_BUSY ? ErrorCode::kBusy : ErrorCode::kDevice,
                     "{}: cannot claim its HID interface ({}); is TI's LightCrafter GUI running?",
                     where, libusb_strerror(static_cast<libusb_error>(rc)));
  }
  return std::unique_ptr<HidTransport>(new UsbHid(context, handle, where));
}

// --- the packet ---------------------------------------------------------------------------------

std::string_view Dlpc350CommandName(uint16_t command) {
  switch (static_cast<Dlpc350Command>(command)) {
    case Dlpc350Command::kPower:
      return "POWER_CONTROL";
    case Dlpc350Command::kLutValidate:
      return "LUT_VALID";
    case Dlpc350Command::kDisplayMode:
      return "DISP_MODE";
    case Dlpc350Command::kHardwareStatus:
      return "STATUS_HW";
    case Dlpc350Command::kSystemStatus:
      return "STATUS_SYS";
    case Dlpc350Command::kMainStatus:
      return "STATUS_MAIN";
    case Dlpc350Command::kTrigOut1:
      return "TRIG_OUT1_CTL";
    case Dlpc350Command::kTrigOut2:
      return "TRIG_OUT2_CTL";
    case Dlpc350Command::kPatternSource:
      return "PAT_DISP_MODE";
    case Dlpc350Command::kPatternTriggerMode:
      return "PAT_TRIG_MODE";
    case Dlpc350Command::kPatternStartStop:
      return "PAT_START_STOP";
    case Dlpc350Command::kExposurePeriod:
      return "PAT_EXPO_PRD";
    case Dlpc350Command::kPatternConfig:
      return "PAT_CONFIG";
    case Dlpc350Command::kMailboxAddress:
      return "MBOX_ADDRESS";
    case Dlpc350Command::kMailboxControl:
      return "MBOX_CONTROL";
    case Dlpc350Command::kMailboxData:
      return "MBOX_DATA";
  }
  return "unknown command";
}

std::vector<HidReport> EncodeDlpc350(const Dlpc350Packet& p, bool is_reply) {
  std::vector<uint8_t> bytes;
  bytes.push_back((p.read ? kRead : 0) | (p.reply ? kReply : 0) | (p.nack ? kNack : 0));
  bytes.push_back(p.sequence);
  const uint16_t length = static_cast<uint16_t>(p.payload.size() + (is_reply ? 0 : 2));
  bytes.push_back(length & 0xff);
  bytes.push_back(length >> 8);
  if (!is_reply) {
    bytes.push_back(p.command & 0xff);  // CMD3
    bytes.push_back(p.command >> 8);    // CMD2
  }
  bytes.insert(bytes.end(), p.payload.begin(), p.payload.end());
  std::vector<HidReport> reports((bytes.size() + 63) / 64, HidReport{});
  for (size_t i = 0; i < bytes.size(); ++i) reports[i / 64][i % 64] = bytes[i];
  return reports;
}

int Dlpc350ReportCount(const HidReport& first) {
  const size_t length = first[2] | (first[3] << 8);
  return static_cast<int>((4 + std::min(length, kMaxPacket) + 63) / 64);
}

Result<Dlpc350Packet> DecodeDlpc350(std::span<const HidReport> reports, bool is_reply) {
  if (reports.empty()) return MakeError(ErrorCode::kCorrupt, "DLPC350 packet: no report");
  std::vector<uint8_t> bytes;
  for (const auto& r : reports) bytes.insert(bytes.end(), r.begin(), r.end());
  Dlpc350Packet p;
  p.read = bytes[0] & kRead;
  p.reply = bytes[0] & kReply;
  p.nack = bytes[0] & kNack;
  p.sequence = bytes[1];
  const size_t length = bytes[2] | (bytes[3] << 8);
  // A request's length counts CMD3 and CMD2; a reply's counts its data only.
  if (length > kMaxPacket || 4 + length > bytes.size() || (!is_reply && length < 2)) {
    return MakeError(ErrorCode::kCorrupt, "DLPC350 packet: length {} does not fit its {} reports",
                     length, reports.size());
  }
  if (is_reply) {
    p.payload.assign(bytes.begin() + 4, bytes.begin() + 4 + length);
  } else {
    p.command = static_cast<uint16_t>(bytes[4] | (bytes[5] << 8));
    p.payload.assign(bytes.begin() + 6, bytes.begin() + 4 + length);
  }
  return p;
}

uint32_t Dlpc350LutEntry::Encode() const {
  return (trigger & 3) | ((pattern & 0x3f) << 2) | ((bit_depth & 0xf) << 8) | ((leds & 7) << 12) |
         (invert ? 1u << 16 : 0) | (insert_black ? 1u << 17 : 0) | (buffer_swap ? 1u << 18 : 0) |
         (trig_out_previous ? 1u << 19 : 0);
}

Dlpc350LutEntry Dlpc350LutEntry::Decode(uint32_t w) {
  return {static_cast<int>(w & 3),
          static_cast<int>((w >> 2) & 0x3f),
          static_cast<int>((w >> 8) & 0xf),
          static_cast<int>((w >> 12) & 7),
          bool(w & (1u << 16)),
          bool(w & (1u << 17)),
          bool(w & (1u << 18)),
          bool(w & (1u << 19))};
}

std::string Dlpc350Validation::Describe(uint8_t s) {
  std::string out;
  auto add = [&](uint8_t bit, std::string_view text) {
    if (s & bit) out += fmt::format("{}{}", out.empty() ? "" : "; ", text);
  };
  add(kExposureOrPeriod, "exposure or frame period invalid (too short for the bit depth?)");
  add(kPatternNumber, "pattern number invalid for its bit depth");
  add(kTriggerOutOverlap, "trigger out overlaps the next pattern");
  add(kBlackVector, "black vector missing");
  add(kExposureDifference, "exposure must equal the period or be at least 230 us shorter");
  return out.empty() ? "valid" : out;
}

// --- the command layer
// ----------------------------------------------------------------------------

Dlpc350::Dlpc350(std::unique_ptr<HidTransport> transport, Milliseconds timeout)
    : transport_(std::move(transport)), timeout_(timeout) {}

Result<Dlpc350Packet> Dlpc350::Exchange(Dlpc350Packet packet) {
  if (packet.payload.size() + 6 > kMaxPacket) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: {} payload of {} bytes exceeds the DLPC350's 512-byte packets",
                     Describe(), Dlpc350CommandName(packet.command), packet.payload.size());
  }
  packet.sequence = ++sequence_;
  for (const auto& report : EncodeDlpc350(packet))
    TOILE_RETURN_IF_ERROR(transport_->Write(report, timeout_));
  // Replies carry the request's sequence number: a late reply to an earlier request is skipped.
  for (int skipped = 0; skipped < 4; ++skipped) {
    TOILE_ASSIGN_OR_RETURN(HidReport first, transport_->Read(timeout_));
    std::vector<HidReport> reports{first};
    for (int i = 1; i < Dlpc350ReportCount(first); ++i) {
      TOILE_ASSIGN_OR_RETURN(HidReport more, transport_->Read(timeout_));
      reports.push_back(more);
    }
    TOILE_ASSIGN_OR_RETURN(Dlpc350Packet reply, DecodeDlpc350(reports, true));
    if (reply.sequence != packet.sequence) continue;
    if (reply.nack) {
      return MakeError(ErrorCode::kDevice, "{}: the DLPC350 refused {} ({:04X}) with a NACK",
                       Describe(), Dlpc350CommandName(packet.command), packet.command);
    }
    return reply;
  }
  return MakeError(ErrorCode::kDevice, "{}: no reply to {} with its sequence number", Describe(),
                   Dlpc350CommandName(packet.command));
}

Status Dlpc350::Write(Dlpc350Command command, std::vector<uint8_t> payload) {
  TOILE_ASSIGN_OR_RETURN(
      Dlpc350Packet reply,
      Exchange({false, true, false, 0, static_cast<uint16_t>(command), std::move(payload)}));
  return Ok();
}

Result<std::vector<uint8_t>> Dlpc350::Read(Dlpc350Command command, std::vector<uint8_t> payload) {
  TOILE_ASSIGN_OR_RETURN(
      Dlpc350Packet reply,
      Exchange({true, true, false, 0, static_cast<uint16_t>(command), std::move(payload)}));
  if (reply.payload.empty()) {
    return MakeError(ErrorCode::kDevice, "{}: empty reply to {}", Describe(),
                     Dlpc350CommandName(static_cast<uint16_t>(command)));
  }
  return reply.payload;
}

// --- the projector ------------------------------------------------------------------------------

Status LightCrafterOptions::Validate() const {
  return Check()
      .That(driver.empty() || driver == "lightcrafter", "driver", "must be lightcrafter")
      .Nested("display", display.Validate())
      .InRange("frame_period_us", frame_period_us, 1000.0, 1e6)
      .Positive("exposure_us", exposure_us)
      .That(exposure_us == frame_period_us || frame_period_us - exposure_us >= 230, "exposure_us",
            "must equal frame_period_us or be at least 230 us shorter (DLPC350)")
      .InRange("trigger_rising_delay_us", trigger_rising_delay_us, -20.05, 7.2)
      .InRange("trigger_falling_delay_us", trigger_falling_delay_us, -20.05, 7.2)
      .Positive("usb_timeout_ms", usb_timeout_ms)
      .Positive("validate_timeout_ms", validate_timeout_ms)
      .Done();
}

Result<LightCrafterOptions> ReadLightCrafterOptions(const ConfigNode& section) {
  return ReadConfig<LightCrafterOptions>(section);
}

LightCrafterProjector::LightCrafterProjector(LightCrafterOptions options,
                                             std::unique_ptr<Dlpc350> device,
                                             std::unique_ptr<DisplayProjector> display,
                                             TransportFactory reopen)
    : options_(std::move(options)),
      reopen_(std::move(reopen)),
      device_(std::move(device)),
      display_(std::move(display)),
      usb_where_(device_->Describe()) {}

Result<std::unique_ptr<LightCrafterProjector>> LightCrafterProjector::Open(
    LightCrafterOptions options, std::unique_ptr<HidTransport> transport, TransportFactory reopen) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  if (!reopen && !transport) {
    reopen = [serial = options.serial] {
      return OpenUsbHid(kLightCrafterVendor, kLightCrafterProduct, serial);
    };
  }
  if (!transport) {
    TOILE_ASSIGN_OR_RETURN(transport, reopen());
  }
  auto device =
      std::make_unique<Dlpc350>(std::move(transport), ToMilliseconds(options.usb_timeout_ms));
  TOILE_ASSIGN_OR_RETURN(auto display, DisplayProjector::Open(options.display));
  std::unique_ptr<LightCrafterProjector> projector(new LightCrafterProjector(
      std::move(options), std::move(device), std::move(display), std::move(reopen)));
  TOILE_RETURN_IF_ERROR(projector->StartVideoSequence());
  return projector;
}

std::string LightCrafterProjector::Describe() const {
  std::lock_guard lock(where_mutex_);
  return fmt::format("lightcrafter projector at {}", usb_where_);
}

DeviceIdentity LightCrafterProjector::Identity() const {
  std::lock_guard lock(where_mutex_);
  return {"lightcrafter", "Texas Instruments", "DLP LightCrafter 4500", options_.serial,
          usb_where_};
}

Status LightCrafterProjector::StartVideoSequence() {
  std::lock_guard lock(mutex_);
  running_ = false;
  using C = Dlpc350Command;
  auto step = [&](C command, std::vector<uint8_t> payload) -> Status {
    if (Status s = device_->Write(command, std::move(payload)); !s) {
      return std::unexpected(
          s.error().WithContext(fmt::format("{}: setting up the pattern sequence", Describe())));
    }
    return Ok();
  };
  TOILE_RETURN_IF_ERROR(step(C::kPower, {0}));               // out of standby
  TOILE_RETURN_IF_ERROR(step(C::kPatternStartStop, {0}));    // stopped before any change
  TOILE_RETURN_IF_ERROR(step(C::kDisplayMode, {1}));         // pattern-sequence mode
  TOILE_RETURN_IF_ERROR(step(C::kPatternSource, {0}));       // patterns from the video port
  TOILE_RETURN_IF_ERROR(step(C::kPatternTriggerMode, {0}));  // each pattern on VSYNC
  std::vector<uint8_t> timing;
  PutU32(timing, static_cast<uint32_t>(std::lround(options_.exposure_us)));
  PutU32(timing, static_cast<uint32_t>(std::lround(options_.frame_period_us)));
  TOILE_RETURN_IF_ERROR(step(C::kExposurePeriod, timing));
  TOILE_RETURN_IF_ERROR(
      step(C::kPatternConfig, {0, 1, 0, 0}));  // 1 entry, repeat, 1 per TRIG_OUT2, 1 image
  TOILE_RETURN_IF_ERROR(step(C::kTrigOut1, {static_cast<uint8_t>(options_.trigger_invert ? 1 : 0),
                                            TriggerDelayCode(options_.trigger_rising_delay_us),
                                            TriggerDelayCode(options_.trigger_falling_delay_us)}));
  // The pattern LUT through the mailbox: the green channel of each video frame, 8 bits, all LEDs.
  const uint32_t entry = Dlpc350LutEntry{0, 0, 8, 7, false, false, true, false}.Encode();
  TOILE_RETURN_IF_ERROR(step(C::kMailboxControl, {2}));
  TOILE_RETURN_IF_ERROR(step(C::kMailboxAddress, {0}));
  TOILE_RETURN_IF_ERROR(
      step(C::kMailboxData, {static_cast<uint8_t>(entry), static_cast<uint8_t>(entry >> 8),
                             static_cast<uint8_t>(entry >> 16)}));
  TOILE_RETURN_IF_ERROR(step(C::kMailboxControl, {0}));
  TOILE_RETURN_IF_ERROR(step(C::kMailboxControl, {1}));  // the image LUT: image 0
  TOILE_RETURN_IF_ERROR(step(C::kMailboxAddress, {0}));
  TOILE_RETURN_IF_ERROR(step(C::kMailboxData, {0}));
  TOILE_RETURN_IF_ERROR(step(C::kMailboxControl, {0}));
  TOILE_RETURN_IF_ERROR(step(C::kLutValidate, {}));
  const auto deadline =
      SteadyClock::now() + std::chrono::duration<double, std::milli>(options_.validate_timeout_ms);
  for (;;) {
    TOILE_ASSIGN_OR_RETURN(std::vector<uint8_t> status, device_->Read(C::kLutValidate));
    if (!(status[0] & Dlpc350Validation::kBusy)) {
      if (status[0] != 0) {
        return MakeError(ErrorCode::kDevice, "{}: the DLPC350 rejected the pattern sequence: {}",
                         Describe(), Dlpc350Validation::Describe(status[0]));
      }
      break;
    }
    if (SteadyClock::now() >= deadline) {
      return MakeError(ErrorCode::kTimeout, "{}: the DLPC350 was still validating after {} ms",
                       Describe(), options_.validate_timeout_ms);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(kValidatePollMs));
  }
  TOILE_RETURN_IF_ERROR(step(C::kPatternStartStop, {2}));
  running_ = true;
  Logger("drivers.lightcrafter")
      ->info("{}: pattern sequence running from the video port ({} us exposure, {} us period)",
             Describe(), options_.exposure_us, options_.frame_period_us);
  return Ok();
}

ProjectorCapabilities LightCrafterProjector::Capabilities() const {
  ProjectorCapabilities caps = display_->Capabilities();
  caps.trigger_modes = {TriggerMode::kFreeRun, TriggerMode::kSoftware, TriggerMode::kHardware};
  return caps;
}

Status LightCrafterProjector::Prepare(const PatternSequence& sequence, Milliseconds timeout) {
  TOILE_RETURN_IF_ERROR(display_->Prepare(sequence, timeout));
  bool running;
  {
    std::lock_guard lock(mutex_);
    running = running_;
  }
  return running ? Ok() : StartVideoSequence();
}

Status LightCrafterProjector::Show(int index, Milliseconds timeout, std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(CheckHealth());
  return display_->Show(index, timeout, stop);
}

// The HDMI side first: a black frame must not wait for a USB link that may be hanging (the
// emergency stop darkens the projector through here).
Status LightCrafterProjector::ShowSolid(uint8_t level, Milliseconds timeout) {
  TOILE_RETURN_IF_ERROR(display_->ShowSolid(level, timeout));
  return CheckHealth();
}

// TRIG_OUT1 pulses once per pattern whatever the camera does with it: every mode is served.
Status LightCrafterProjector::SetTriggerOutput(TriggerMode) { return Ok(); }

std::optional<int> LightCrafterProjector::Showing() const { return display_->Showing(); }

Status LightCrafterProjector::CheckHealth() {
  std::lock_guard lock(mutex_);
  auto status = device_->Read(Dlpc350Command::kMainStatus);
  if (!status) return std::unexpected(status.error());
  if (!running_)
    return MakeError(ErrorCode::kDevice, "{}: the pattern sequence is not running", Describe());
  return display_->CheckHealth();
}

Status LightCrafterProjector::ReopenUsb() {
  std::lock_guard lock(mutex_);
  if (device_->Read(Dlpc350Command::kMainStatus)) return Ok();
  if (!reopen_)
    return MakeError(ErrorCode::kDisconnected, "{}: the USB side does not answer", Describe());
  TOILE_ASSIGN_OR_RETURN(auto transport, reopen_());
  device_ =
      std::make_unique<Dlpc350>(std::move(transport), ToMilliseconds(options_.usb_timeout_ms));
  {
    std::lock_guard where(where_mutex_);
    usb_where_ = device_->Describe();
  }
  Logger("drivers.lightcrafter")->info("{}: the USB side reopened", Describe());
  return Ok();
}

// Both sides: the HDMI output and the USB link (reopened when it no longer answers), then the
// pattern sequence set up again.
Status LightCrafterProjector::Reconnect(Milliseconds timeout, std::stop_token stop) {
  return RetryWithBackoff(Describe(), timeout, stop, 200, 2000, [&]() -> Status {
    if (!display_->CheckHealth()) TOILE_RETURN_IF_ERROR(display_->Reconnect(timeout, stop));
    TOILE_RETURN_IF_ERROR(ReopenUsb());
    return StartVideoSequence();
  });
}

Status RegisterLightCrafterDrivers(DeviceRegistry& registry) {
  return registry.RegisterProjector(
      "lightcrafter", "TI DLP LightCrafter 4500: USB control, patterns over HDMI",
      [](const ConfigNode& section) -> Result<std::unique_ptr<Projector>> {
        TOILE_ASSIGN_OR_RETURN(LightCrafterOptions options, ReadLightCrafterOptions(section));
        TOILE_ASSIGN_OR_RETURN(auto projector, LightCrafterProjector::Open(std::move(options)));
        return std::unique_ptr<Projector>(std::move(projector));
      },
      CheckByReading(ReadLightCrafterOptions));
}

}  // namespace toile::drivers
