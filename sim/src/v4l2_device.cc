#include "v4l2_device.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "toile/core/log.h"

namespace toile::sim {
namespace {

using Clock = std::chrono::steady_clock;
constexpr uint32_t kPage = 4096;           // mmap offsets are page-aligned cookies: index * kPage
constexpr double kAutoExposureUs = 10000;  // what the camera picks when exposure is automatic

uint8_t Clamp8(double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

EmulatedV4l2Device::EmulatedV4l2Device(std::shared_ptr<SimWorld> world, EmulatedV4l2Options options,
                                       ShowingFn showing)
    : world_(std::move(world)), options_(std::move(options)), showing_(std::move(showing)) {
  Reset();
  producer_ = std::jthread([this](std::stop_token stop) { Produce(stop); });
}

EmulatedV4l2Device::~EmulatedV4l2Device() {
  producer_.request_stop();
  changed_.notify_all();
}

void EmulatedV4l2Device::Reset() {
  for (auto& b : buffers_) retired_.push_back(b.memory);
  buffers_.clear();
  queued_.clear();
  done_.clear();
  streaming_ = false;
  owner_ = -1;
  ++epoch_;
  sequence_ = 0;
  fourcc_ = V4L2_PIX_FMT_GREY;
  controls_ = {{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY, 0, 3,
                V4L2_EXPOSURE_APERTURE_PRIORITY},
               {V4L2_CID_EXPOSURE_ABSOLUTE, 100, 1, 10000, 100},
               {V4L2_CID_GAIN, 0, 0, 24, 0},
               {V4L2_CID_FOCUS_AUTO, 1, 0, 1, 1},
               {V4L2_CID_AUTO_WHITE_BALANCE, 1, 0, 1, 1}};
  pending_.clear();
  effective_auto_ = V4L2_EXPOSURE_APERTURE_PRIORITY;
  effective_exposure_ = 100;
  effective_gain_ = 0;
}

void EmulatedV4l2Device::Violation(std::string what) {
  Logger("sim")->warn("emulated V4L2 device {}: {}", options_.path, what);
  violations_.push_back(std::move(what));
}

int EmulatedV4l2Device::Fail(int error) const {
  errno = error;
  return -1;
}

bool EmulatedV4l2Device::Valid(int fd) const { return fds_.contains(fd); }

EmulatedV4l2Device::Control* EmulatedV4l2Device::FindControl(uint32_t id) {
  for (auto& c : controls_)
    if (c.id == id) return &c;
  return nullptr;
}

int EmulatedV4l2Device::Open(const char* path, int flags) {
  std::lock_guard lock(mutex_);
  if (options_.path != path || !present_) return Fail(ENOENT);
  const int fd = next_fd_++;
  fds_[fd] = {generation_, flags};
  return fd;
}

int EmulatedV4l2Device::Close(int fd) {
  std::lock_guard lock(mutex_);
  if (!Valid(fd)) return Fail(EBADF);
  if (owner_ == fd && fds_[fd].first == generation_) {
    // Closing the owner stops streaming and frees the buffers (mapped memory stays until munmap).
    streaming_ = false;
    for (auto& b : buffers_) retired_.push_back(b.memory);
    buffers_.clear();
    queued_.clear();
    done_.clear();
    owner_ = -1;
    ++epoch_;
  }
  fds_.erase(fd);
  changed_.notify_all();
  return 0;
}

void EmulatedV4l2Device::FillFormat(v4l2_format& f) const {
  const auto& in = world_->rig().camera.intrinsics;
  auto& pix = f.fmt.pix;
  pix.width = in.width;
  pix.height = in.height;
  pix.pixelformat = fourcc_;
  pix.field = V4L2_FIELD_NONE;
  pix.colorspace = V4L2_COLORSPACE_SRGB;
  const uint32_t bpp = fourcc_ == V4L2_PIX_FMT_GREY ? 1 : fourcc_ == V4L2_PIX_FMT_MJPEG ? 0 : 2;
  pix.bytesperline = bpp * pix.width;
  pix.sizeimage = bpp ? pix.bytesperline * pix.height : pix.width * pix.height * 3;
}

void EmulatedV4l2Device::FillBuffer(int index, v4l2_buffer& b) const {
  const Buffer& buffer = buffers_[index];
  b.index = index;
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.length = static_cast<uint32_t>(buffer.memory->size());
  b.m.offset = index * kPage;
  b.bytesused = buffer.bytesused;
  b.sequence = buffer.sequence;
  b.field = V4L2_FIELD_NONE;
  b.flags = buffer.flags | (buffer.state == State::kQueued ? V4L2_BUF_FLAG_QUEUED : 0) |
            (buffer.state == State::kDone ? V4L2_BUF_FLAG_DONE : 0) |
            (buffer.mapped ? V4L2_BUF_FLAG_MAPPED : 0);
  b.timestamp.tv_sec = buffer.timestamp_ns / 1000000000;
  b.timestamp.tv_usec = (buffer.timestamp_ns % 1000000000) / 1000;
}

// One case per ioctl the driver may issue, each with the V4L2 specification's semantics and
// errors. Kept as one switch (longer than most functions here) because it reads as the
// specification's list: each case is a few lines under the one lock.
int EmulatedV4l2Device::Ioctl(int fd, unsigned long request, void* arg) {
  std::unique_lock lock(mutex_);
  if (!Valid(fd)) return Fail(EBADF);
  if (fds_[fd].first != generation_ || !present_) return Fail(ENODEV);
  const bool nonblocking = fds_[fd].second & O_NONBLOCK;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* cap = static_cast<v4l2_capability*>(arg);
      std::memset(cap, 0, sizeof *cap);
      std::snprintf(reinterpret_cast<char*>(cap->driver), sizeof cap->driver, "toile-sim");
      std::snprintf(reinterpret_cast<char*>(cap->card), sizeof cap->card, "%s",
                    options_.card.c_str());
      std::snprintf(reinterpret_cast<char*>(cap->bus_info), sizeof cap->bus_info, "sim:%s",
                    options_.path.c_str());
      cap->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* desc = static_cast<v4l2_fmtdesc*>(arg);
      std::vector<uint32_t> offered = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16};
      if (options_.mjpeg) offered.insert(offered.end(), {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG});
      if (desc->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc->index >= offered.size())
        return Fail(EINVAL);
      desc->pixelformat = offered[desc->index];
      desc->flags = desc->pixelformat == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_TRY_FMT:
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Fail(EINVAL);
      if (request == VIDIOC_G_FMT) {
        FillFormat(*f);
        return 0;
      }
      if (request == VIDIOC_S_FMT && !buffers_.empty()) {
        Violation("VIDIOC_S_FMT while buffers are allocated");
        return Fail(EBUSY);
      }
      const uint32_t wanted = f->fmt.pix.pixelformat;
      const bool offered =
          wanted == V4L2_PIX_FMT_GREY || wanted == V4L2_PIX_FMT_Y16 ||
          (options_.mjpeg && (wanted == V4L2_PIX_FMT_YUYV || wanted == V4L2_PIX_FMT_MJPEG));
      const uint32_t current = fourcc_;
      fourcc_ = offered ? wanted : V4L2_PIX_FMT_GREY;  // the spec: adjust, do not refuse
      FillFormat(*f);
      if (request == VIDIOC_TRY_FMT) fourcc_ = current;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP)
        return Fail(EINVAL);
      if (owner_ != -1 && owner_ != fd) return Fail(EBUSY);
      if (streaming_) {
        Violation("VIDIOC_REQBUFS while streaming");
        return Fail(EBUSY);
      }
      if (std::any_of(buffers_.begin(), buffers_.end(), [](const Buffer& b) { return b.mapped; })) {
        Violation("VIDIOC_REQBUFS while buffers are still mapped");
        return Fail(EBUSY);
      }
      for (auto& b : buffers_) retired_.push_back(b.memory);
      buffers_.clear();
      queued_.clear();
      done_.clear();
      ++epoch_;
      if (r->count == 0) {
        owner_ = -1;
        return 0;
      }
      r->count = std::clamp<uint32_t>(r->count, 2, options_.max_buffers);
      v4l2_format f{};
      FillFormat(f);
      for (uint32_t i = 0; i < r->count; ++i) {
        buffers_.push_back(
            {std::make_shared<std::vector<uint8_t>>(f.fmt.pix.sizeimage), State::kDequeued});
      }
      owner_ = fd;
      return 0;
    }
    case VIDIOC_QUERYBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->index >= buffers_.size())
        return Fail(EINVAL);
      FillBuffer(static_cast<int>(b->index), *b);
      return 0;
    }
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (owner_ != fd) return Fail(EBUSY);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
          b->index >= buffers_.size()) {
        Violation(fmt::format("VIDIOC_QBUF of buffer {} (of {})", b->index, buffers_.size()));
        return Fail(EINVAL);
      }
      Buffer& buffer = buffers_[b->index];
      if (buffer.state != State::kDequeued) {
        Violation(fmt::format("VIDIOC_QBUF of buffer {}, already queued", b->index));
        return Fail(EINVAL);
      }
      buffer.state = State::kQueued;
      queued_.push_back(static_cast<int>(b->index));
      FillBuffer(static_cast<int>(b->index), *b);
      changed_.notify_all();
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (owner_ != fd) return Fail(EBUSY);
      if (!streaming_) {
        Violation("VIDIOC_DQBUF while not streaming");
        return Fail(EINVAL);
      }
      if (done_.empty()) {
        if (nonblocking) return Fail(EAGAIN);
        changed_.wait(lock, [&] { return !done_.empty() || !streaming_ || !present_; });
        if (!present_) return Fail(ENODEV);
        if (done_.empty()) return Fail(EINVAL);
      }
      const int index = done_.front();
      done_.pop_front();
      buffers_[index].state = State::kDequeued;
      FillBuffer(index, *b);
      return 0;
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Fail(EINVAL);
      if (owner_ != fd) return Fail(EBUSY);
      if (request == VIDIOC_STREAMON) {
        if (buffers_.empty()) {
          Violation("VIDIOC_STREAMON without buffers");
          return Fail(EINVAL);
        }
        streaming_ = true;
      } else {
        // All buffers come back to the application, queued or done.
        streaming_ = false;
        for (auto& buffer : buffers_) buffer.state = State::kDequeued;
        queued_.clear();
        done_.clear();
        ++epoch_;
      }
      changed_.notify_all();
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* q = static_cast<v4l2_queryctrl*>(arg);
      const Control* c = FindControl(q->id);
      if (!c) return Fail(EINVAL);
      q->type = q->id == V4L2_CID_EXPOSURE_AUTO ? V4L2_CTRL_TYPE_MENU
                : q->id == V4L2_CID_FOCUS_AUTO || q->id == V4L2_CID_AUTO_WHITE_BALANCE
                    ? V4L2_CTRL_TYPE_BOOLEAN
                    : V4L2_CTRL_TYPE_INTEGER;
      q->minimum = c->minimum;
      q->maximum = c->maximum;
      q->step = 1;
      q->default_value = c->default_value;
      q->flags = 0;
      std::snprintf(reinterpret_cast<char*>(q->name), sizeof q->name, "%s",
                    q->id == V4L2_CID_EXPOSURE_AUTO        ? "Auto Exposure"
                    : q->id == V4L2_CID_EXPOSURE_ABSOLUTE  ? "Exposure Time, Absolute"
                    : q->id == V4L2_CID_FOCUS_AUTO         ? "Focus, Automatic Continuous"
                    : q->id == V4L2_CID_AUTO_WHITE_BALANCE ? "White Balance, Automatic"
                                                           : "Gain");
      return 0;
    }
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      Control* control = FindControl(c->id);
      if (!control) return Fail(EINVAL);
      if (request == VIDIOC_G_CTRL) {
        c->value = control->value;
        return 0;
      }
      if (c->id == V4L2_CID_EXPOSURE_ABSOLUTE &&
          FindControl(V4L2_CID_EXPOSURE_AUTO)->value != V4L2_EXPOSURE_MANUAL) {
        Violation("V4L2_CID_EXPOSURE_ABSOLUTE written while exposure is automatic");
        return Fail(EACCES);
      }
      if (c->id == V4L2_CID_EXPOSURE_AUTO && c->value != V4L2_EXPOSURE_MANUAL &&
          c->value != V4L2_EXPOSURE_APERTURE_PRIORITY) {
        return Fail(EINVAL);
      }
      control->value = std::clamp(c->value, control->minimum, control->maximum);
      c->value = control->value;
      pending_.push_back({c->id, control->value,
                          sequence_ + static_cast<uint32_t>(options_.control_latency_frames)});
      return 0;
    }
    default:
      return Fail(ENOTTY);
  }
}

void* EmulatedV4l2Device::Mmap(size_t length, int, int flags, int fd, off_t offset) {
  std::lock_guard lock(mutex_);
  if (!Valid(fd)) return Fail(EBADF), MAP_FAILED;
  if (fds_[fd].first != generation_ || !present_) return Fail(ENODEV), MAP_FAILED;
  const size_t index = static_cast<size_t>(offset) / kPage;
  if (!(flags & MAP_SHARED) || offset % kPage || index >= buffers_.size() ||
      length > buffers_[index].memory->size()) {
    Violation(fmt::format("mmap of {} bytes at offset {}", length, offset));
    return Fail(EINVAL), MAP_FAILED;
  }
  buffers_[index].mapped = true;
  return buffers_[index].memory->data();
}

int EmulatedV4l2Device::Munmap(void* address, size_t) {
  std::lock_guard lock(mutex_);
  for (auto& b : buffers_) {
    if (b.memory->data() == address) {
      b.mapped = false;
      return 0;
    }
  }
  for (const auto& memory : retired_)
    if (memory->data() == address)
      return 0;  // its device is gone; the mapping was all that was left
  Violation("munmap of an address that was never mapped");
  return Fail(EINVAL);
}

int EmulatedV4l2Device::Poll(pollfd* fds, nfds_t n, int timeout_ms) {
  std::unique_lock lock(mutex_);
  auto ready = [&] {
    int count = 0;
    for (nfds_t i = 0; i < n; ++i) {
      auto& p = fds[i];
      p.revents = 0;
      if (!Valid(p.fd)) {
        p.revents = POLLNVAL;
      } else if (fds_[p.fd].first != generation_ || !present_) {
        p.revents = POLLERR | POLLHUP;
      } else if (!streaming_ || owner_ != p.fd) {
        p.revents = POLLERR;  // the spec: poll fails this way before STREAMON
      } else if (!done_.empty()) {
        p.revents = p.events & (POLLIN | POLLRDNORM);
      }
      count += p.revents != 0;
    }
    return count;
  };
  if (int count = ready()) return count;
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (timeout_ms < 0 ? (changed_.wait(lock), true)
                        : changed_.wait_until(lock, deadline) != std::cv_status::timeout) {
    if (int count = ready()) return count;
  }
  return ready();
}

void EmulatedV4l2Device::Unplug() {
  std::lock_guard lock(mutex_);
  present_ = false;
  streaming_ = false;
  ++epoch_;
  changed_.notify_all();
}

void EmulatedV4l2Device::Replug() {
  std::lock_guard lock(mutex_);
  ++generation_;
  present_ = true;
  Reset();
  changed_.notify_all();
}

std::vector<std::string> EmulatedV4l2Device::Violations() const {
  std::lock_guard lock(mutex_);
  return violations_;
}

int EmulatedV4l2Device::queued_buffers() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(std::count_if(buffers_.begin(), buffers_.end(), [](const Buffer& b) {
    return b.state != State::kDequeued;
  }));
}

int EmulatedV4l2Device::mapped_buffers() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(
      std::count_if(buffers_.begin(), buffers_.end(), [](const Buffer& b) { return b.mapped; }));
}

int EmulatedV4l2Device::open_descriptors() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(fds_.size());
}

int32_t EmulatedV4l2Device::control(uint32_t id) const {
  std::lock_guard lock(mutex_);
  for (const auto& c : controls_)
    if (c.id == id) return c.value;
  return -1;
}

double EmulatedV4l2Device::exposure_us() const {
  std::lock_guard lock(mutex_);
  return effective_auto_ == V4L2_EXPOSURE_MANUAL ? effective_exposure_ * 100.0 : kAutoExposureUs;
}

void EmulatedV4l2Device::Encode(const AnyImage& image, Buffer& buffer) const {
  uint8_t* out = buffer.memory->data();
  const size_t capacity = buffer.memory->size();
  buffer.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  if (fourcc_ == V4L2_PIX_FMT_GREY || fourcc_ == V4L2_PIX_FMT_Y16) {
    std::visit(
        [&](const auto& im) {
          const size_t bytes = std::min(
              capacity, static_cast<size_t>(im.width()) * im.height() * sizeof(im.data()[0]));
          std::memcpy(out, im.data(), bytes);
          buffer.bytesused = static_cast<uint32_t>(bytes);
        },
        image);
    return;
  }
  const auto& rgb = std::get<Image<uint8_t>>(image);
  if (fourcc_ == V4L2_PIX_FMT_YUYV) {
    // BT.601, limited range: what UVC cameras send and OpenCV's YUV2RGB_YUYV reads.
    size_t k = 0;
    for (int y = 0; y < rgb.height(); ++y) {
      for (int x = 0; x + 1 < rgb.width(); x += 2) {
        double ys[2], u = 0, v = 0;
        for (int i = 0; i < 2; ++i) {
          const double r = rgb(x + i, y, 0), g = rgb(x + i, y, 1), b = rgb(x + i, y, 2);
          ys[i] = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255;
          u += 0.5 * (128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255);
          v += 0.5 * (128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255);
        }
        out[k++] = Clamp8(ys[0]);
        out[k++] = Clamp8(u);
        out[k++] = Clamp8(ys[1]);
        out[k++] = Clamp8(v);
      }
    }
    buffer.bytesused = static_cast<uint32_t>(k);
    return;
  }
  cv::Mat bgr;
  cv::cvtColor(ToMat(rgb), bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});
  if (jpeg.size() > capacity) buffer.flags |= V4L2_BUF_FLAG_ERROR;
  const size_t bytes = std::min(capacity, jpeg.size());
  std::memcpy(out, jpeg.data(), bytes);
  buffer.bytesused = static_cast<uint32_t>(bytes);
}

void EmulatedV4l2Device::Produce(std::stop_token stop) {
  const auto interval = std::chrono::duration<double, std::milli>(options_.frame_interval_ms);
  while (!stop.stop_requested()) {
    std::unique_lock lock(mutex_);
    if (!streaming_ || !present_) {
      changed_.wait_for(lock, interval,
                        [&] { return stop.stop_requested() || (streaming_ && present_); });
      continue;
    }
    const auto start = Clock::now();
    const uint32_t sequence = sequence_++;
    for (auto it = pending_.begin(); it != pending_.end();) {
      if (it->from_sequence > sequence) {
        ++it;
        continue;
      }
      if (it->id == V4L2_CID_EXPOSURE_AUTO) effective_auto_ = it->value;
      if (it->id == V4L2_CID_EXPOSURE_ABSOLUTE) effective_exposure_ = it->value;
      if (it->id == V4L2_CID_GAIN) effective_gain_ = it->value;
      it = pending_.erase(it);
    }
    const double exposure =
        effective_auto_ == V4L2_EXPOSURE_MANUAL ? effective_exposure_ * 100.0 : kAutoExposureUs;
    const auto frame_end =
        start + std::max(std::chrono::duration_cast<Clock::duration>(interval),
                         std::chrono::duration_cast<Clock::duration>(
                             std::chrono::duration<double, std::micro>(exposure)));
    if (queued_.empty()) {  // no buffer to fill: the frame is lost, its sequence number skipped
      changed_.wait_until(lock, frame_end, [&] { return stop.stop_requested(); });
      continue;
    }
    const int index = queued_.front();
    queued_.pop_front();
    const uint64_t epoch = epoch_;
    const uint32_t fourcc = fourcc_;
    const double gain_db = effective_gain_;
    lock.unlock();

    RenderedFrame rendered{showing_ ? showing_() : std::nullopt, {}, exposure};
    SensorOptions sensor = world_->rig().camera.sensor.AtDepth(fourcc == V4L2_PIX_FMT_Y16 ? 16 : 8);
    sensor.color = fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_MJPEG;
    rendered.image = world_->Capture(exposure, gain_db, sensor);
    std::this_thread::sleep_until(frame_end);

    lock.lock();
    if (epoch != epoch_ || index >= static_cast<int>(buffers_.size()))
      continue;  // taken back meanwhile
    Buffer& buffer = buffers_[index];
    Encode(rendered.image, buffer);
    buffer.sequence = sequence;
    buffer.timestamp_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                              (start + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double, std::micro>(exposure)))
                                  .time_since_epoch())
                              .count();
    buffer.state = State::kDone;
    done_.push_back(index);
    frames_.Add(sequence, std::move(rendered));
    changed_.notify_all();
  }
}

}  // namespace toile::sim
