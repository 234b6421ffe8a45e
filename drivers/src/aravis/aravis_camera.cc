#include "aravis/aravis_camera.h"

#include <arv.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <thread>

#include "../frame_decode.h"
#include "../reopen.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

using SteadyClock = std::chrono::steady_clock;
constexpr gint64 kPopSliceUs = 20000;  // how often a waiting capture looks at its stop token

// Takes a GError and turns it into an Error about `what`.
Error TakeError(GError*& error, ErrorCode code, std::string_view device, std::string_view what) {
  std::string message = error ? error->message : "unknown error";
  g_clear_error(&error);
  return Error(code, fmt::format("{}: {}: {}", device, what, message));
}

struct PixelFormatInfo {
  PixelFormat format;
  ArvPixelFormat arv;
  int bytes;
  bool bayer;
};
constexpr PixelFormatInfo kFormats[] = {
    {PixelFormat::kMono8, ARV_PIXEL_FORMAT_MONO_8, 1, false},
    {PixelFormat::kMono12, ARV_PIXEL_FORMAT_MONO_12, 2, false},
    {PixelFormat::kMono16, ARV_PIXEL_FORMAT_MONO_16, 2, false},
    {PixelFormat::kBayerRG8, ARV_PIXEL_FORMAT_BAYER_RG_8, 1, true},
    {PixelFormat::kBayerRG12, ARV_PIXEL_FORMAT_BAYER_RG_12, 2, true},
    {PixelFormat::kBayerRG16, ARV_PIXEL_FORMAT_BAYER_RG_16, 2, true},
};

const PixelFormatInfo* FindFormat(ArvPixelFormat arv) {
  for (const auto& f : kFormats)
    if (f.arv == arv) return &f;
  return nullptr;
}

}  // namespace

Status AravisCameraOptions::Validate() const {
  return Check()
      .That(driver.empty() || driver == "aravis", "driver", "must be aravis")
      .AtLeast("region[0]", region[0], 0)
      .AtLeast("region[1]", region[1], 0)
      .AtLeast("region[2]", region[2], 0)
      .AtLeast("region[3]", region[3], 0)
      .That((region[2] == 0) == (region[3] == 0), "region",
            "needs both a width and a height, or neither")
      .InRange("buffers", buffers, 2, 256)
      .InRange("packet_size", packet_size, 0, 16384)
      .NotEmpty("hardware_trigger_line", hardware_trigger_line)
      .NonNegative("trigger_settle_ms", trigger_settle_ms)
      .Positive("late_frame_ms", late_frame_ms)
      .Positive("backoff_initial_ms", backoff_initial_ms)
      .AtLeast("backoff_max_ms", backoff_max_ms, backoff_initial_ms)
      .Done();
}

Result<AravisCameraOptions> ReadAravisCameraOptions(const ConfigNode& section) {
  return ReadConfig<AravisCameraOptions>(section);
}

AravisCamera::AravisCamera(AravisCameraOptions options) : options_(std::move(options)) {
  identity_.driver = "aravis";
  identity_.model = options_.id;
  identity_.serial = options_.serial;
}

AravisCamera::~AravisCamera() {
  std::lock_guard lock(mutex_);
  CloseLocked();
}

std::string AravisCamera::Describe() const { return Identity().Describe("camera"); }
DeviceIdentity AravisCamera::Identity() const {
  std::lock_guard lock(identity_mutex_);
  return identity_;
}

Result<std::unique_ptr<AravisCamera>> AravisCamera::Open(AravisCameraOptions options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<AravisCamera> camera(new AravisCamera(std::move(options)));
  std::lock_guard lock(camera->mutex_);
  TOILE_RETURN_IF_ERROR(camera->OpenLocked());
  camera->settings_.exposure_us = arv_camera_get_exposure_time(camera->camera_, nullptr);
  camera->settings_.gain_db = arv_camera_get_gain(camera->camera_, nullptr);
  if (const auto* f = FindFormat(arv_camera_get_pixel_format(camera->camera_, nullptr))) {
    camera->settings_.pixel_format = f->format;
  }
  camera->settings_.trigger = TriggerMode::kFreeRun;
  return camera;
}

// The Aravis id of the camera the options name (by id, by serial, or the only one), its
// identity noted; an error lists what Aravis sees.
Result<std::string> AravisCamera::FindLocked() {
  if (options_.fake_interface) arv_enable_interface("Fake");
  arv_update_device_list();
  const unsigned n = arv_get_n_devices();
  std::string found, id;
  for (unsigned i = 0; i < n; ++i) {
    const std::string device = arv_get_device_id(i) ? arv_get_device_id(i) : "";
    const std::string serial = arv_get_device_serial_nbr(i) ? arv_get_device_serial_nbr(i) : "";
    found += fmt::format("{}{} (serial {})", found.empty() ? "" : ", ", device, serial);
    if ((!options_.id.empty() && device == options_.id) ||
        (options_.id.empty() && !options_.serial.empty() && serial == options_.serial) ||
        (options_.id.empty() && options_.serial.empty() && n == 1)) {
      id = device;
      std::lock_guard identity(identity_mutex_);  // the control-lost callback's thread reads it
      identity_.vendor = arv_get_device_vendor(i) ? arv_get_device_vendor(i) : "";
      identity_.model = arv_get_device_model(i) ? arv_get_device_model(i) : "";
      identity_.serial = serial;
      identity_.address = arv_get_device_address(i) ? arv_get_device_address(i) : "";
    }
  }
  if (id.empty()) {
    const std::string wanted = !options_.id.empty() ? fmt::format("id '{}'", options_.id)
                               : !options_.serial.empty()
                                   ? fmt::format("serial '{}'", options_.serial)
                                   : std::string("the only camera (say which: id or serial)");
    return MakeError(ErrorCode::kNotFound,
                     "aravis camera with {} not found; Aravis sees {} device(s){}{}. Check that "
                     "the camera is powered "
                     "and cabled, that a GigE camera is on this host's subnet (arv-tool-0.8 lists "
                     "what Aravis sees), "
                     "and that a USB3 Vision camera's udev rule gives this user access",
                     wanted, n, n ? ": " : "", found);
  }
  return id;
}

// What the open camera can do: its region, pixel formats, exposure and gain bounds, triggers.
CameraCapabilities AravisCamera::QueryCapabilitiesLocked() {
  GError* error = nullptr;
  CameraCapabilities caps;
  gint x = 0, y = 0;
  arv_camera_get_region(camera_, &x, &y, &caps.width, &caps.height, &error);
  g_clear_error(&error);
  guint count = 0;
  if (const char** names =
          arv_camera_dup_available_pixel_formats_as_strings(camera_, &count, &error)) {
    for (guint i = 0; i < count; ++i) {
      for (const auto& f : kFormats)
        if (EnumToString(f.format) == names[i]) caps.pixel_formats.push_back(f.format);
    }
    g_free(names);
  }
  g_clear_error(&error);
  arv_camera_get_exposure_time_bounds(camera_, &caps.exposure_min_us, &caps.exposure_max_us,
                                      &error);
  g_clear_error(&error);
  arv_camera_get_gain_bounds(camera_, &caps.gain_min_db, &caps.gain_max_db, &error);
  g_clear_error(&error);
  caps.trigger_modes = {TriggerMode::kFreeRun};
  if (arv_camera_is_software_trigger_supported(camera_, nullptr))
    caps.trigger_modes.push_back(TriggerMode::kSoftware);
  if (const char** sources = arv_camera_dup_available_trigger_sources(camera_, &count, &error)) {
    for (guint i = 0; i < count; ++i)
      if (options_.hardware_trigger_line == sources[i])
        caps.trigger_modes.push_back(TriggerMode::kHardware);
    g_free(sources);
  }
  g_clear_error(&error);
  return caps;
}

Status AravisCamera::OpenLocked() {
  TOILE_ASSIGN_OR_RETURN(const std::string id, FindLocked());
  GError* error = nullptr;
  camera_ = arv_camera_new(id.c_str(), &error);
  if (!camera_) {
    const bool denied = error && std::string(error->message).find("ermission") != std::string::npos;
    return std::unexpected(
        TakeError(error, denied ? ErrorCode::kPermission : ErrorCode::kDevice, Describe(),
                  "cannot open it (is another program holding its control channel?)"));
  }
  lost_ = false;
  g_signal_connect(arv_camera_get_device(camera_), "control-lost",
                   G_CALLBACK(&AravisCamera::OnControlLost), this);

  const auto& r = options_.region;
  if (r[2] > 0) {
    arv_camera_set_region(camera_, r[0], r[1], r[2], r[3], &error);
    if (error)
      return std::unexpected(TakeError(error, ErrorCode::kInvalidArgument, Describe(), "region"));
  }
  if (arv_camera_is_gv_device(camera_)) {
    if (options_.packet_size > 0) {
      arv_camera_gv_set_packet_size(camera_, options_.packet_size, &error);
    } else {
      arv_camera_gv_auto_packet_size(camera_, &error);
    }
    if (error)
      return std::unexpected(
          TakeError(error, ErrorCode::kDevice, Describe(), "negotiating the packet size"));
    packet_size_ = static_cast<int>(arv_camera_gv_get_packet_size(camera_, nullptr));
  }

  capabilities_ = QueryCapabilitiesLocked();
  if (configured_) TOILE_RETURN_IF_ERROR(ApplyLocked(settings_));
  return StartStreamLocked();
}

void AravisCamera::CloseLocked() {
  StopStreamLocked();
  if (camera_) {
    g_signal_handlers_disconnect_by_data(arv_camera_get_device(camera_), this);
    g_object_unref(camera_);
    camera_ = nullptr;
  }
}

void AravisCamera::OnControlLost(void*, void* self) {
  auto* camera = static_cast<AravisCamera*>(self);
  camera->lost_ = true;
  Logger("drivers.aravis")
      ->warn("{}: control lost (the camera vanished or stopped answering)", camera->Describe());
}

Status AravisCamera::StartStreamLocked() {
  GError* error = nullptr;
  payload_ = arv_camera_get_payload(camera_, &error);
  if (error)
    return std::unexpected(
        TakeError(error, ErrorCode::kDevice, Describe(), "reading the payload size"));
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, &error);
  if (!stream_)
    return std::unexpected(TakeError(error, ErrorCode::kDevice, Describe(), "creating the stream"));
  if (ARV_IS_GV_STREAM(stream_)) {
    g_object_set(stream_, "packet-resend",
                 options_.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                        : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                 nullptr);
  }
  for (int i = 0; i < options_.buffers; ++i)
    arv_stream_push_buffer(stream_, arv_buffer_new(payload_, nullptr));
  arv_camera_set_acquisition_mode(camera_, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  if (!error) arv_camera_start_acquisition(camera_, &error);
  if (error)
    return std::unexpected(
        TakeError(error, ErrorCode::kDevice, Describe(), "starting acquisition"));
  return Ok();
}

void AravisCamera::StopStreamLocked() {
  if (!stream_) return;
  if (camera_) arv_camera_stop_acquisition(camera_, nullptr);
  guint64 completed = 0, failures = 0, underruns = 0;
  arv_stream_get_statistics(stream_, &completed, &failures, &underruns);
  stats_.stream_failures += failures;
  stats_.stream_underruns += underruns;
  g_object_unref(stream_);  // frees the buffers it holds
  stream_ = nullptr;
}

Status AravisCamera::ApplyLocked(const CaptureSettings& s) {
  GError* error = nullptr;
  const std::string device = Describe();
  arv_camera_set_pixel_format_from_string(
      camera_, std::string(EnumToString(s.pixel_format)).c_str(), &error);
  if (error)
    return std::unexpected(TakeError(error, ErrorCode::kDevice, device, "setting pixel_format"));
  arv_camera_set_exposure_time(camera_, s.exposure_us, &error);
  if (error)
    return std::unexpected(TakeError(error, ErrorCode::kDevice, device, "setting exposure_us"));
  arv_camera_set_gain(camera_, s.gain_db, &error);
  if (error)
    return std::unexpected(TakeError(error, ErrorCode::kDevice, device, "setting gain_db"));
  switch (s.trigger) {
    case TriggerMode::kFreeRun:
      arv_camera_clear_triggers(camera_, &error);
      break;
    case TriggerMode::kSoftware:
      arv_camera_set_trigger(camera_, "Software", &error);
      break;
    case TriggerMode::kHardware:
      arv_camera_set_trigger(camera_, options_.hardware_trigger_line.c_str(), &error);
      break;
  }
  if (error)
    return std::unexpected(TakeError(error, ErrorCode::kDevice, device, "setting the trigger"));
  if (options_.trigger_settle_ms > 0) SleepMilliseconds(options_.trigger_settle_ms);
  return Ok();
}

CameraCapabilities AravisCamera::Capabilities() const {
  std::lock_guard lock(mutex_);
  return capabilities_;
}

CaptureSettings AravisCamera::Settings() const {
  std::lock_guard lock(mutex_);
  return settings_;
}

Result<CaptureSettings> AravisCamera::Configure(const CaptureSettings& wanted) {
  std::lock_guard lock(mutex_);
  if (auto ok = capabilities_.Supports(wanted); !ok)
    return std::unexpected(ok.error().WithContext(Describe()));
  if (lost_ || !camera_)
    return MakeError(ErrorCode::kDisconnected, "{}: the camera is gone; reconnect it", Describe());
  // The payload changes with the pixel format: the stream is rebuilt around the new settings.
  StopStreamLocked();
  TOILE_RETURN_IF_ERROR(ApplyLocked(wanted));
  CaptureSettings applied = wanted;
  applied.exposure_us = arv_camera_get_exposure_time(camera_, nullptr);
  applied.gain_db = arv_camera_get_gain(camera_, nullptr);
  settings_ = applied;
  configured_ = true;
  TOILE_RETURN_IF_ERROR(StartStreamLocked());
  return applied;
}

int AravisCamera::FlushLocked() {
  int dropped = 0;
  while (ArvBuffer* buffer = arv_stream_try_pop_buffer(stream_)) {
    arv_stream_push_buffer(stream_, buffer);
    ++dropped;
  }
  stats_.stale_dropped += dropped;
  return dropped;
}

Result<int> AravisCamera::FlushStale() {
  std::lock_guard lock(mutex_);
  if (!stream_)
    return MakeError(ErrorCode::kDisconnected, "{}: not streaming; reconnect it", Describe());
  return FlushLocked();
}

bool AravisCamera::HealthyLocked() {
  if (lost_ || !camera_) return false;
  GError* error = nullptr;
  arv_camera_get_exposure_time(camera_, &error);
  if (!error) return true;
  g_clear_error(&error);
  lost_ = true;
  return false;
}

// A software trigger, once any frame a capture gave up on has come or counts as lost (the
// camera may still be busy with it and drop a new trigger), and once the frames that came while
// nobody waited are dropped; `trigger_time_ns` is when it was sent.
Status AravisCamera::TriggerLocked(SteadyClock::time_point deadline, Milliseconds timeout,
                                   std::stop_token stop, const std::string& device,
                                   uint64_t& trigger_time_ns) {
  while (SteadyClock::now() < quiet_until_) {
    if (stop.stop_requested()) return std::unexpected(CancelledError(device, "capture"));
    if (SteadyClock::now() >= deadline)
      return std::unexpected(TimeoutError(device, "capture", timeout));
    if (ArvBuffer* late = arv_stream_timeout_pop_buffer(stream_, kPopSliceUs)) {
      arv_stream_push_buffer(stream_, late);
      ++stats_.stale_dropped;
    }
  }
  FlushLocked();  // frames that came while nobody waited
  trigger_time_ns = static_cast<uint64_t>(g_get_real_time()) * 1000;
  GError* error = nullptr;
  arv_camera_software_trigger(camera_, &error);
  if (error) {
    lost_ = !HealthyLocked();
    return std::unexpected(TakeError(error, lost_ ? ErrorCode::kDisconnected : ErrorCode::kDevice,
                                     device, "software trigger"));
  }
  return Ok();
}

// The frame a buffer holds, decoded; its leader's size checked against the camera's before
// anything is allocated for it.
Result<Frame> AravisCamera::DecodeBufferLocked(ArvBuffer* buffer, const std::string& device) {
  Frame frame;
  frame.settings = settings_;
  frame.bit_depth = BitDepth(settings_.pixel_format);
  frame.device_timestamp_ns = static_cast<int64_t>(arv_buffer_get_timestamp(buffer));
  frame.host_timestamp_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(SteadyClock::now().time_since_epoch())
          .count();
  frame.complete = arv_buffer_get_status(buffer) == ARV_BUFFER_STATUS_SUCCESS;
  const PixelFormatInfo* format = FindFormat(arv_buffer_get_image_pixel_format(buffer));
  if (!format) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: frame in pixel format {:#x}, which Toile does not decode", device,
                     static_cast<uint32_t>(arv_buffer_get_image_pixel_format(buffer)));
  }
  size_t size = 0;
  const auto* data = static_cast<const uint8_t*>(arv_buffer_get_data(buffer, &size));
  const int width = arv_buffer_get_image_width(buffer),
            height = arv_buffer_get_image_height(buffer);
  // The leader's size against what the camera can send, before anything is allocated for it.
  if (width <= 0 || height <= 0 || width > capabilities_.width || height > capabilities_.height) {
    return MakeError(ErrorCode::kDevice,
                     "{}: a frame whose leader says {}x{} pixels, from a camera of {}x{}", device,
                     width, height, capabilities_.width, capabilities_.height);
  }
  const size_t stride = static_cast<size_t>(width) * format->bytes;
  frame.image =
      format->bytes == 1
          ? DecodeRaw<uint8_t>(data, size, width, height, stride, format->bayer, frame.complete)
          : DecodeRaw<uint16_t>(data, size, width, height, stride, format->bayer, frame.complete);
  frame.debayered = format->bayer;
  frame.sequence = ++stats_.frames;
  frame.device_frame_id = arv_buffer_get_frame_id(buffer);
  if (!frame.complete) {
    ++stats_.incomplete;
    Logger("drivers.aravis")
        ->warn("{}: frame {} arrived incomplete (status {})", device, frame.sequence,
               static_cast<int>(arv_buffer_get_status(buffer)));
  }
  return frame;
}

Result<Frame> AravisCamera::Capture(Milliseconds timeout, std::stop_token stop) {
  std::lock_guard lock(mutex_);
  const std::string device = Describe();
  if (lost_ || !stream_) {
    return MakeError(ErrorCode::kDisconnected,
                     "{}: the camera is gone (unplugged, powered off or unreachable); "
                     "frames already taken are kept; reconnect it",
                     device);
  }
  const bool triggered = settings_.trigger == TriggerMode::kSoftware;
  const auto deadline = SteadyClock::now() + timeout;
  uint64_t trigger_time_ns = 0;
  if (triggered) {
    TOILE_RETURN_IF_ERROR(TriggerLocked(deadline, timeout, stop, device, trigger_time_ns));
  }
  // A triggered frame given up on may still come: the next capture must not take it for its own.
  auto owe = [&] {
    if (triggered) {
      quiet_until_ = SteadyClock::now() +
                     std::chrono::duration_cast<SteadyClock::duration>(
                         std::chrono::duration<double, std::milli>(options_.late_frame_ms));
    }
  };
  for (;;) {
    if (stop.stop_requested()) {
      owe();
      return std::unexpected(CancelledError(device, "capture"));
    }
    const auto left =
        std::chrono::duration_cast<std::chrono::microseconds>(deadline - SteadyClock::now())
            .count();
    if (left <= 0) break;
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, std::min<gint64>(left, kPopSliceUs));
    if (!buffer) {
      if (lost_) break;
      continue;
    }
    // Every buffer popped goes back to the stream, whatever becomes of its frame.
    struct Return {
      ArvStream* stream;
      ArvBuffer* buffer;
      ~Return() { arv_stream_push_buffer(stream, buffer); }
    } give_back{stream_, buffer};
    if (triggered && arv_buffer_get_system_timestamp(buffer) < trigger_time_ns) {
      ++stats_.stale_dropped;
      continue;
    }
    return DecodeBufferLocked(buffer, device);
  }
  ++stats_.timeouts;
  owe();
  if (!HealthyLocked()) {
    return MakeError(ErrorCode::kDisconnected,
                     "{}: the camera stopped answering during a capture (removed, powered "
                     "off or unreachable); frames already taken are kept; reconnect it",
                     device);
  }
  return std::unexpected(TimeoutError(device, "capture", timeout));
}

Status AravisCamera::CheckHealth() {
  std::lock_guard lock(mutex_);
  if (!HealthyLocked()) return MakeError(ErrorCode::kDisconnected, "{}: not answering", Describe());
  return Ok();
}

Status AravisCamera::Reconnect(Milliseconds timeout, std::stop_token stop) {
  return ReopenWithBackoff(
      Describe(), timeout, stop, options_.backoff_initial_ms, options_.backoff_max_ms, mutex_,
      [this] { CloseLocked(); }, [this] { return OpenLocked(); }, stats_.reconnects);
}

AravisCameraStats AravisCamera::Stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

int AravisCamera::packet_size() const {
  std::lock_guard lock(mutex_);
  return packet_size_;
}

Status RegisterAravisDrivers(DeviceRegistry& registry) {
  return registry.RegisterCamera(
      "aravis", "GigE Vision / USB3 Vision camera (Aravis)",
      [](const ConfigNode& section) -> Result<std::unique_ptr<Camera>> {
        TOILE_ASSIGN_OR_RETURN(AravisCameraOptions options, ReadAravisCameraOptions(section));
        TOILE_ASSIGN_OR_RETURN(auto camera, AravisCamera::Open(std::move(options)));
        return std::unique_ptr<Camera>(std::move(camera));
      },
      CheckByReading(ReadAravisCameraOptions));
}

}  // namespace toile::drivers
