#include "v4l2/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "../frame_decode.h"
#include "../reopen.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::drivers {
namespace {

using SteadyClock = std::chrono::steady_clock;
constexpr int kPollSliceMs = 20;  // how often a waiting capture looks at its stop token

class SystemIo final : public V4l2Io {
 public:
  int Open(const char* path, int flags) override { return ::open(path, flags); }
  int Close(int fd) override { return ::close(fd); }
  int Ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(nullptr, length, prot, flags, fd, offset);
  }
  int Munmap(void* address, size_t length) override { return ::munmap(address, length); }
  int Poll(pollfd* fds, nfds_t n, int timeout_ms) override { return ::poll(fds, n, timeout_ms); }
};

struct FormatInfo {
  PixelFormat format;
  uint32_t fourcc;
  int bytes;  // per pixel of the raw formats; 0 for YUYV and MJPEG
  bool bayer;
};
constexpr FormatInfo kFormats[] = {
    {PixelFormat::kMono8, V4L2_PIX_FMT_GREY, 1, false},
    {PixelFormat::kMono12, V4L2_PIX_FMT_Y12, 2, false},
    {PixelFormat::kMono16, V4L2_PIX_FMT_Y16, 2, false},
    {PixelFormat::kBayerRG8, V4L2_PIX_FMT_SRGGB8, 1, true},
    {PixelFormat::kBayerRG12, V4L2_PIX_FMT_SRGGB12, 2, true},
    {PixelFormat::kBayerRG16, V4L2_PIX_FMT_SRGGB16, 2, true},
    {PixelFormat::kYuyv, V4L2_PIX_FMT_YUYV, 0, false},
    {PixelFormat::kMjpeg, V4L2_PIX_FMT_MJPEG, 0, false},
};

const FormatInfo* ByFourcc(uint32_t fourcc) {
  for (const auto& f : kFormats)
    if (f.fourcc == fourcc) return &f;
  return nullptr;
}
const FormatInfo* ByFormat(PixelFormat format) {
  for (const auto& f : kFormats)
    if (f.format == format) return &f;
  return nullptr;
}

std::string Fourcc(uint32_t f) {
  return {static_cast<char>(f & 0xff), static_cast<char>((f >> 8) & 0xff),
          static_cast<char>((f >> 16) & 0xff), static_cast<char>((f >> 24) & 0xff)};
}

bool IsGone(int e) { return e == ENODEV || e == ENXIO || e == EBADF; }

}  // namespace

std::shared_ptr<V4l2Io> SystemV4l2Io() { return std::make_shared<SystemIo>(); }

Status V4l2CameraOptions::Validate() const {
  return Check()
      .That(driver.empty() || driver == "v4l2", "driver", "must be v4l2")
      .NotEmpty("device", device)
      .NonNegative("width", width)
      .NonNegative("height", height)
      .That((width == 0) == (height == 0), "width", "needs a height too (or neither)")
      .InRange("buffers", buffers, 2, 32)
      .InRange("settle_frames", settle_frames, 0, 30)
      .Positive("gain_per_db", gain_per_db)
      .Positive("backoff_initial_ms", backoff_initial_ms)
      .AtLeast("backoff_max_ms", backoff_max_ms, backoff_initial_ms)
      .Done();
}

Result<V4l2CameraOptions> ReadV4l2CameraOptions(const ConfigNode& section) {
  return ReadConfig<V4l2CameraOptions>(section);
}

V4l2Camera::V4l2Camera(V4l2CameraOptions options, std::shared_ptr<V4l2Io> io)
    : options_(std::move(options)), io_(std::move(io)) {
  identity_.driver = "v4l2";
  identity_.address = options_.device;
}

V4l2Camera::~V4l2Camera() {
  std::lock_guard lock(mutex_);
  CloseLocked();
}

std::string V4l2Camera::Describe() const { return identity_.Describe("camera"); }
DeviceIdentity V4l2Camera::Identity() const {
  std::lock_guard lock(mutex_);
  return identity_;
}

Result<std::unique_ptr<V4l2Camera>> V4l2Camera::Open(V4l2CameraOptions options,
                                                     std::shared_ptr<V4l2Io> io) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<V4l2Camera> camera(new V4l2Camera(std::move(options), std::move(io)));
  std::lock_guard lock(camera->mutex_);
  TOILE_RETURN_IF_ERROR(camera->OpenLocked());
  return camera;
}

Status V4l2Camera::Xioctl(unsigned long request, void* arg, std::string_view what) {
  int rc;
  do {
    rc = io_->Ioctl(fd_, request, arg);
  } while (rc == -1 && errno == EINTR);
  if (rc != -1) return Ok();
  const int e = errno;
  if (IsGone(e)) return std::unexpected(Lost(what));
  const ErrorCode code = e == EBUSY    ? ErrorCode::kBusy
                         : e == EINVAL ? ErrorCode::kUnsupported
                                       : ErrorCode::kDevice;
  return MakeError(code, "{}: {} failed: {}", Describe(), what, std::strerror(e));
}

Error V4l2Camera::Lost(std::string_view what) {
  lost_ = true;
  return Error(
      ErrorCode::kDisconnected,
      fmt::format(
          "{}: the camera is gone ({}: unplugged?); frames already taken are kept; reconnect it",
          Describe(), what));
}

Status V4l2Camera::OpenLocked() {
  fd_ = io_->Open(options_.device.c_str(), O_RDWR | O_NONBLOCK);
  if (fd_ < 0) {
    const int e = errno;
    if (e == EACCES || e == EPERM) {
      return MakeError(ErrorCode::kPermission,
                       "{}: permission denied; add the user to the 'video' group", Describe());
    }
    if (e == EBUSY) return MakeError(ErrorCode::kBusy, "{}: in use by another program", Describe());
    return MakeError(
        ErrorCode::kNotFound,
        "{}: cannot open ({}); check that the camera is plugged in (v4l2-ctl --list-devices lists "
        "them) and the path (prefer /dev/v4l/by-id/...)",
        Describe(), std::strerror(e));
  }
  lost_ = false;
  v4l2_capability cap{};
  TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_QUERYCAP, &cap, "VIDIOC_QUERYCAP"));
  const uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  identity_.model = reinterpret_cast<const char*>(cap.card);
  identity_.serial = reinterpret_cast<const char*>(cap.bus_info);
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: not a streaming video capture device (capabilities {:#x})", Describe(),
                     caps);
  }
  CameraCapabilities c;
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (io_->Ioctl(fd_, VIDIOC_ENUM_FMT, &desc) == -1) break;
    if (const auto* f = ByFourcc(desc.pixelformat)) c.pixel_formats.push_back(f->format);
  }
  if (c.pixel_formats.empty()) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: offers none of the formats Toile reads (GREY, Y12, Y16, RGGB, "
                     "YUYV, MJPG)",
                     Describe());
  }
  v4l2_queryctrl exposure{};
  exposure.id = V4L2_CID_EXPOSURE_ABSOLUTE;
  has_exposure_ = io_->Ioctl(fd_, VIDIOC_QUERYCTRL, &exposure) == 0 &&
                  !(exposure.flags & V4L2_CTRL_FLAG_DISABLED);
  c.exposure_min_us = has_exposure_ ? exposure.minimum * 100.0 : 1;
  c.exposure_max_us = has_exposure_ ? exposure.maximum * 100.0 : 1e9;
  v4l2_queryctrl gain{};
  gain.id = V4L2_CID_GAIN;
  has_gain_ =
      io_->Ioctl(fd_, VIDIOC_QUERYCTRL, &gain) == 0 && !(gain.flags & V4L2_CTRL_FLAG_DISABLED);
  c.gain_min_db = has_gain_ ? gain.minimum / options_.gain_per_db : 0;
  c.gain_max_db = has_gain_ ? gain.maximum / options_.gain_per_db : 0;
  c.trigger_modes = {TriggerMode::kFreeRun, TriggerMode::kSoftware};
  capabilities_ = c;
  if (!has_exposure_)
    Logger("drivers.v4l2")
        ->warn("{}: no manual exposure control; exposure_us cannot be set", Describe());

  const PixelFormat format = configured_ ? settings_.pixel_format : c.pixel_formats.front();
  TOILE_RETURN_IF_ERROR(SetFormatLocked(format));
  if (!configured_) {
    settings_.pixel_format = format;
    settings_.trigger = TriggerMode::kFreeRun;
  } else {
    CaptureSettings applied = settings_;
    TOILE_RETURN_IF_ERROR(SetControlsLocked(settings_, applied));
    settings_ = applied;
  }
  return StartLocked();
}

Status V4l2Camera::SetFormatLocked(PixelFormat format) {
  const FormatInfo* info = ByFormat(format);
  if (!info)
    return MakeError(ErrorCode::kUnsupported, "{}: pixel format {} is not a V4L2 format",
                     Describe(), EnumToString(format));
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_G_FMT, &f, "VIDIOC_G_FMT"));
  if (options_.width > 0) {
    f.fmt.pix.width = options_.width;
    f.fmt.pix.height = options_.height;
  }
  f.fmt.pix.pixelformat = info->fourcc;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_S_FMT, &f, "VIDIOC_S_FMT"));
  // The device may change what was asked: what it returns is what it will send.
  if (f.fmt.pix.pixelformat != info->fourcc) {
    return MakeError(ErrorCode::kUnsupported, "{}: asked for {}, the device chose {}", Describe(),
                     Fourcc(info->fourcc), Fourcc(f.fmt.pix.pixelformat));
  }
  if (options_.width > 0 && (static_cast<int>(f.fmt.pix.width) != options_.width ||
                             static_cast<int>(f.fmt.pix.height) != options_.height)) {
    Logger("drivers.v4l2")
        ->warn("{}: asked for {}x{}, the device gives {}x{}", Describe(), options_.width,
               options_.height, f.fmt.pix.width, f.fmt.pix.height);
  }
  // What the driver says is checked before any buffer is read through it: a size Toile can
  // allocate, and rows no shorter than their pixels (YUYV takes 2 bytes a pixel).
  const size_t pixel_bytes =
      info->fourcc == V4L2_PIX_FMT_YUYV ? 2 : size_t(std::max(info->bytes, 1));
  if (f.fmt.pix.width == 0 || f.fmt.pix.height == 0 || f.fmt.pix.width > 1u << 16 ||
      f.fmt.pix.height > 1u << 16)
    return MakeError(ErrorCode::kDevice, "{}: the device reports frames of {}x{} pixels",
                     Describe(), f.fmt.pix.width, f.fmt.pix.height);
  if (info->fourcc != V4L2_PIX_FMT_MJPEG &&
      (f.fmt.pix.bytesperline > (1u << 20) ||
       (f.fmt.pix.bytesperline != 0 && f.fmt.pix.bytesperline < f.fmt.pix.width * pixel_bytes)))
    return MakeError(ErrorCode::kDevice,
                     "{}: the device reports {} bytes a line for {} pixels of {} bytes", Describe(),
                     f.fmt.pix.bytesperline, f.fmt.pix.width, pixel_bytes);
  fourcc_ = f.fmt.pix.pixelformat;
  width_ = static_cast<int>(f.fmt.pix.width);
  height_ = static_cast<int>(f.fmt.pix.height);
  bytes_per_line_ = f.fmt.pix.bytesperline != 0 ? static_cast<int>(f.fmt.pix.bytesperline)
                                                : static_cast<int>(f.fmt.pix.width * pixel_bytes);
  image_size_ = f.fmt.pix.sizeimage;
  capabilities_.width = width_;
  capabilities_.height = height_;
  return Ok();
}

Status V4l2Camera::StartLocked() {
  v4l2_requestbuffers request{};
  request.count = options_.buffers;
  request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  request.memory = V4L2_MEMORY_MMAP;
  TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_REQBUFS, &request, "VIDIOC_REQBUFS"));
  if (request.count < 2) {
    return MakeError(ErrorCode::kDevice, "{}: the device granted {} buffers; streaming needs 2",
                     Describe(), request.count);
  }
  for (uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_QUERYBUF, &b, "VIDIOC_QUERYBUF"));
    void* data = io_->Mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (data == MAP_FAILED) {
      return MakeError(ErrorCode::kDevice, "{}: mmap of buffer {} failed: {}", Describe(), i,
                       std::strerror(errno));
    }
    buffers_.push_back({data, b.length});
  }
  for (uint32_t i = 0; i < request.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_QBUF, &b, "VIDIOC_QBUF"));
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_STREAMON, &type, "VIDIOC_STREAMON"));
  streaming_ = true;
  last_sequence_ = -1;
  return Ok();
}

void V4l2Camera::StopLocked() {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    io_->Ioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (const auto& b : buffers_) io_->Munmap(b.data, b.length);
  if (!buffers_.empty()) {
    v4l2_requestbuffers none{};
    none.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    none.memory = V4L2_MEMORY_MMAP;
    io_->Ioctl(fd_, VIDIOC_REQBUFS, &none);
  }
  buffers_.clear();
}

void V4l2Camera::CloseLocked() {
  StopLocked();
  if (fd_ >= 0) io_->Close(fd_);
  fd_ = -1;
}

Status V4l2Camera::SetControlsLocked(const CaptureSettings& s, CaptureSettings& applied) {
  // Structured light needs the picture fixed between frames: automatic focus and white balance
  // off where the device has them.
  for (uint32_t id : {static_cast<uint32_t>(V4L2_CID_FOCUS_AUTO),
                      static_cast<uint32_t>(V4L2_CID_AUTO_WHITE_BALANCE)}) {
    v4l2_queryctrl query{};
    query.id = id;
    if (io_->Ioctl(fd_, VIDIOC_QUERYCTRL, &query) != 0 || (query.flags & V4L2_CTRL_FLAG_DISABLED))
      continue;
    v4l2_control off{id, 0};
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_S_CTRL, &off,
                                 id == V4L2_CID_FOCUS_AUTO
                                     ? "turning off V4L2_CID_FOCUS_AUTO"
                                     : "turning off V4L2_CID_AUTO_WHITE_BALANCE"));
  }
  if (has_exposure_) {
    // Manual mode first: an automatic exposure would refuse (or override) the absolute value.
    v4l2_control mode{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL};
    if (io_->Ioctl(fd_, VIDIOC_S_CTRL, &mode) == -1 && IsGone(errno))
      return std::unexpected(Lost("VIDIOC_S_CTRL"));
    v4l2_control exposure{V4L2_CID_EXPOSURE_ABSOLUTE,
                          static_cast<int32_t>(std::lround(s.exposure_us / 100))};
    TOILE_RETURN_IF_ERROR(
        Xioctl(VIDIOC_S_CTRL, &exposure, "setting exposure_us (V4L2_CID_EXPOSURE_ABSOLUTE)"));
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_G_CTRL, &exposure, "reading V4L2_CID_EXPOSURE_ABSOLUTE"));
    applied.exposure_us = exposure.value * 100.0;
  }
  if (has_gain_) {
    v4l2_control gain{V4L2_CID_GAIN,
                      static_cast<int32_t>(std::lround(s.gain_db * options_.gain_per_db))};
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_S_CTRL, &gain, "setting gain_db (V4L2_CID_GAIN)"));
    TOILE_RETURN_IF_ERROR(Xioctl(VIDIOC_G_CTRL, &gain, "reading V4L2_CID_GAIN"));
    applied.gain_db = gain.value / options_.gain_per_db;
  }
  // The device applies controls a frame or two late: the next frames are not to be trusted, and
  // each may have been exposed with the old settings or the new ones.
  settle_left_ = options_.settle_frames;
  settle_exposure_us_ = std::max(settings_.exposure_us, applied.exposure_us);
  changed_at_ = not_before_ = SteadyClock::now();
  return Ok();
}

CameraCapabilities V4l2Camera::Capabilities() const {
  std::lock_guard lock(mutex_);
  return capabilities_;
}

CaptureSettings V4l2Camera::Settings() const {
  std::lock_guard lock(mutex_);
  return settings_;
}

Result<CaptureSettings> V4l2Camera::Configure(const CaptureSettings& wanted) {
  std::lock_guard lock(mutex_);
  if (auto ok = capabilities_.Supports(wanted); !ok)
    return std::unexpected(ok.error().WithContext(Describe()));
  if (lost_ || fd_ < 0)
    return MakeError(ErrorCode::kDisconnected, "{}: the camera is gone; reconnect it", Describe());
  if (ByFormat(wanted.pixel_format)->fourcc != fourcc_) {
    StopLocked();  // the format cannot change while buffers are allocated
    TOILE_RETURN_IF_ERROR(SetFormatLocked(wanted.pixel_format));
    TOILE_RETURN_IF_ERROR(StartLocked());
  }
  CaptureSettings applied = wanted;
  TOILE_RETURN_IF_ERROR(SetControlsLocked(wanted, applied));
  settings_ = applied;
  configured_ = true;
  return applied;
}

int64_t V4l2Camera::StartNs(const v4l2_buffer& b) const {
  const int64_t stamp_ns =
      static_cast<int64_t>(b.timestamp.tv_sec) * 1000000000 + b.timestamp.tv_usec * 1000;
  const bool end_of_frame =
      (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  // While settling, a frame's exposure is the old one or the new one: the longer, so that a frame
  // begun before the change never looks begun after it.
  const double exposure_us = settle_left_ > 0 ? std::max(settings_.exposure_us, settle_exposure_us_)
                                              : settings_.exposure_us;
  return stamp_ns - (end_of_frame ? static_cast<int64_t>(exposure_us * 1000) : 0);
}

int V4l2Camera::FlushLocked() {
  int dropped = 0;
  for (;;) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (io_->Ioctl(fd_, VIDIOC_DQBUF, &b) == -1) {
      if (IsGone(errno)) lost_ = true;
      break;
    }
    if (settle_left_ > 0 && StartNs(b) >= changed_at_.time_since_epoch().count()) --settle_left_;
    io_->Ioctl(fd_, VIDIOC_QBUF, &b);
    ++dropped;
  }
  stats_.stale_dropped += dropped;
  not_before_ = std::max(not_before_, SteadyClock::now());
  return dropped;
}

Result<int> V4l2Camera::FlushStale() {
  std::lock_guard lock(mutex_);
  if (lost_ || !streaming_)
    return MakeError(ErrorCode::kDisconnected, "{}: not streaming; reconnect it", Describe());
  const int dropped = FlushLocked();
  if (lost_) return std::unexpected(Lost("VIDIOC_DQBUF"));
  return dropped;
}

// The frame a dequeued buffer holds, decoded (MJPEG, YUYV, or raw grey or Bayer).
Frame V4l2Camera::DecodeBufferLocked(const v4l2_buffer& b, int64_t stamp_ns) {
  const FormatInfo* format = ByFourcc(fourcc_);
  const auto* data = static_cast<const uint8_t*>(buffers_[b.index].data);
  const size_t used = std::min<size_t>(b.bytesused, buffers_[b.index].length);
  Frame frame;
  frame.settings = settings_;
  frame.bit_depth = BitDepth(settings_.pixel_format);
  frame.device_timestamp_ns = stamp_ns;
  frame.host_timestamp_ns = SteadyClock::now().time_since_epoch().count();
  frame.device_frame_id = b.sequence;
  frame.complete = !(b.flags & V4L2_BUF_FLAG_ERROR);
  if (format->fourcc == V4L2_PIX_FMT_MJPEG) {
    cv::Mat decoded = cv::imdecode(
        cv::Mat(1, static_cast<int>(used), CV_8U, const_cast<uint8_t*>(data)), cv::IMREAD_COLOR);
    Image<uint8_t> rgb(width_, height_, 3, 0);
    if (decoded.cols == width_ && decoded.rows == height_) {
      cv::Mat out = ToMat(rgb);
      cv::cvtColor(decoded, out, cv::COLOR_BGR2RGB);
    } else {
      frame.complete = false;
    }
    frame.image = std::move(rgb);
  } else if (format->fourcc == V4L2_PIX_FMT_YUYV) {
    Image<uint8_t> rgb(width_, height_, 3, 0);
    if (used >= static_cast<size_t>(bytes_per_line_) * height_) {
      cv::Mat out = ToMat(rgb);
      cv::cvtColor(cv::Mat(height_, width_, CV_8UC2, const_cast<uint8_t*>(data), bytes_per_line_),
                   out, cv::COLOR_YUV2RGB_YUYV);
    } else {
      frame.complete = false;
    }
    frame.image = std::move(rgb);
  } else {
    frame.image = format->bytes == 1
                      ? DecodeRaw<uint8_t>(data, used, width_, height_, bytes_per_line_,
                                           format->bayer, frame.complete)
                      : DecodeRaw<uint16_t>(data, used, width_, height_, bytes_per_line_,
                                            format->bayer, frame.complete);
    frame.debayered = format->bayer;
  }
  frame.sequence = ++stats_.frames;
  if (!frame.complete) {
    ++stats_.incomplete;
    Logger("drivers.v4l2")
        ->warn("{}: frame {} (device sequence {}) arrived incomplete", Describe(), frame.sequence,
               b.sequence);
  }
  return frame;
}

Result<Frame> V4l2Camera::Capture(Milliseconds timeout, std::stop_token stop) {
  std::lock_guard lock(mutex_);
  if (lost_ || !streaming_) return std::unexpected(Lost("not streaming"));
  if (settings_.trigger == TriggerMode::kSoftware)
    FlushLocked();  // the frame must begin after this call
  const auto deadline = SteadyClock::now() + timeout;
  for (;;) {
    if (stop.stop_requested()) return std::unexpected(CancelledError(Describe(), "capture"));
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - SteadyClock::now())
            .count();
    if (left <= 0) return std::unexpected(TimeoutError(Describe(), "capture", timeout));
    pollfd p{fd_, POLLIN, 0};
    const int rc = io_->Poll(&p, 1, static_cast<int>(std::min<int64_t>(left, kPollSliceMs)));
    if (rc == -1 && errno != EINTR) return std::unexpected(Lost("poll"));
    if (rc <= 0) continue;
    if (p.revents & (POLLERR | POLLHUP | POLLNVAL))
      return std::unexpected(Lost("poll reported an error"));
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (io_->Ioctl(fd_, VIDIOC_DQBUF, &b) == -1) {
      const int e = errno;
      if (IsGone(e)) return std::unexpected(Lost("VIDIOC_DQBUF"));
      if (e == EAGAIN || e == EINTR || e == EIO) continue;
      return MakeError(ErrorCode::kDevice, "{}: VIDIOC_DQBUF failed: {}", Describe(),
                       std::strerror(e));
    }
    // Every buffer dequeued goes back to the device, whatever becomes of its frame.
    struct Requeue {
      V4l2Camera* self;
      v4l2_buffer buffer;
      ~Requeue() {
        if (self->io_->Ioctl(self->fd_, VIDIOC_QBUF, &buffer) == -1 && IsGone(errno))
          self->lost_ = true;
      }
    } requeue{this, b};
    if (last_sequence_ >= 0 && b.sequence > last_sequence_ + 1)
      stats_.dropped_by_device += b.sequence - last_sequence_ - 1;
    last_sequence_ = b.sequence;
    const int64_t stamp_ns =
        static_cast<int64_t>(b.timestamp.tv_sec) * 1000000000 + b.timestamp.tv_usec * 1000;
    const int64_t start_ns = StartNs(b);
    // The first frames begun after a settings change may still have the old ones; frames begun
    // before the change or before this capture's trigger are stale.
    if (settle_left_ > 0 && start_ns >= changed_at_.time_since_epoch().count()) {
      --settle_left_;
      ++stats_.stale_dropped;
      continue;
    }
    if (start_ns < not_before_.time_since_epoch().count()) {
      ++stats_.stale_dropped;
      continue;
    }
    if (b.index >= buffers_.size()) {
      return MakeError(ErrorCode::kDevice, "{}: the device returned buffer {} of {}", Describe(),
                       b.index, buffers_.size());
    }
    return DecodeBufferLocked(b, stamp_ns);
  }
}

Status V4l2Camera::CheckHealth() {
  std::lock_guard lock(mutex_);
  if (lost_ || fd_ < 0) return MakeError(ErrorCode::kDisconnected, "{}: gone", Describe());
  v4l2_capability cap{};
  return Xioctl(VIDIOC_QUERYCAP, &cap, "VIDIOC_QUERYCAP");
}

Status V4l2Camera::Reconnect(Milliseconds timeout, std::stop_token stop) {
  return ReopenWithBackoff(
      Describe(), timeout, stop, options_.backoff_initial_ms, options_.backoff_max_ms, mutex_,
      [this] { CloseLocked(); }, [this] { return OpenLocked(); }, stats_.reconnects);
}

V4l2CameraStats V4l2Camera::Stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

Status RegisterV4l2Drivers(DeviceRegistry& registry) {
  return registry.RegisterCamera(
      "v4l2", "UVC or other V4L2 camera",
      [](const ConfigNode& section) -> Result<std::unique_ptr<Camera>> {
        TOILE_ASSIGN_OR_RETURN(V4l2CameraOptions options, ReadV4l2CameraOptions(section));
        TOILE_ASSIGN_OR_RETURN(auto camera, V4l2Camera::Open(std::move(options)));
        return std::unique_ptr<Camera>(std::move(camera));
      },
      CheckByReading(ReadV4l2CameraOptions));
}

}  // namespace toile::drivers
