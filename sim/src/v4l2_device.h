// An emulated V4L2 capture device (a UVC camera of the simulated rig) behind the V4L2 driver's
// system-call seam. It follows the V4L2 specification's semantics where a driver can get them
// wrong: S_FMT adjusts what it cannot do and says so in its reply; REQBUFS grants its own count
// and refuses while streaming or mapped; buffers move dequeued -> queued -> done -> dequeued and
// QBUF/DQBUF refuse out of turn; DQBUF on a non-blocking descriptor says EAGAIN; poll reports
// POLLERR when not streaming; exposure is refused (EACCES) while automatic; controls take
// effect `control_latency_frames` late; a frame with no queued buffer is lost (the sequence
// skips); unplugged, everything answers ENODEV and poll POLLERR|POLLHUP.
//
// Each frame renders the simulated world when its exposure begins; what was rendered is kept
// by sequence number for the tests. Calls that break the rules are also recorded (Violations).
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "toile/drivers/v4l2_camera.h"
#include "toile/sim/frame_log.h"
#include "toile/sim/world.h"

struct v4l2_buffer;
struct v4l2_format;

namespace toile::sim {

struct EmulatedV4l2Options {
  std::string path = "/dev/video-sim0";
  std::string card = "Toile simulated UVC camera";
  double frame_interval_ms = 20;
  int control_latency_frames = 2;
  int max_buffers = 8;
  bool mjpeg = true;  // also offer MJPG (and YUYV); GREY and Y16 are always offered
};

class EmulatedV4l2Device : public drivers::V4l2Io {
 public:
  using ShowingFn = std::function<std::optional<int>()>;
  EmulatedV4l2Device(std::shared_ptr<SimWorld> world, EmulatedV4l2Options options,
                     ShowingFn showing = {});
  ~EmulatedV4l2Device() override;

  int Open(const char* path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int prot, int flags, int fd, off_t offset) override;
  int Munmap(void* address, size_t length) override;
  int Poll(pollfd* fds, nfds_t n, int timeout_ms) override;

  // The device leaves (descriptors open on it answer ENODEV from now on) and comes back as a
  // new device: its state is that of a fresh plug-in.
  void Unplug();
  void Replug();

  const FrameLog& frames() const { return frames_; }
  std::vector<std::string> Violations() const;
  int queued_buffers() const;  // buffers the application has handed to the device
  int mapped_buffers() const;
  int open_descriptors() const;        // descriptors the application has open on the device
  double exposure_us() const;          // the exposure frames are taken with now
  int32_t control(uint32_t id) const;  // a control's value as set (-1: no such control)

 private:
  enum class State { kDequeued, kQueued, kDone };
  struct Buffer {
    std::shared_ptr<std::vector<uint8_t>> memory;  // outlives an unplug while still mapped
    State state = State::kDequeued;
    bool mapped = false;
    uint32_t bytesused = 0, sequence = 0, flags = 0;
    int64_t timestamp_ns = 0;
  };
  struct Control {
    uint32_t id;
    int32_t value, minimum, maximum, default_value;
  };
  void Reset();
  void Violation(std::string what);
  int Fail(int error) const;
  bool Valid(int fd) const;
  Control* FindControl(uint32_t id);
  void FillFormat(v4l2_format& format) const;
  void FillBuffer(int index, v4l2_buffer& b) const;
  void Produce(std::stop_token stop);
  void Encode(const AnyImage& image, Buffer& buffer) const;

  std::shared_ptr<SimWorld> world_;
  EmulatedV4l2Options options_;
  ShowingFn showing_;
  FrameLog frames_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  // The device as plugged in now (Reset by Replug).
  uint64_t generation_ = 0;
  bool present_ = true;
  std::map<int, std::pair<uint64_t, int>> fds_;  // fd -> (generation opened on, open flags)
  int next_fd_ = 1000;
  int owner_ = -1;  // the descriptor that holds the buffers
  uint32_t fourcc_ = 0;
  std::vector<Buffer> buffers_;
  std::deque<int> queued_, done_;
  bool streaming_ = false;
  uint32_t sequence_ = 0;
  std::vector<Control> controls_;
  struct Pending {
    uint32_t id;
    int32_t value;
    uint32_t from_sequence;
  };
  std::vector<Pending> pending_;  // control changes not yet in effect
  int32_t effective_exposure_ = 0, effective_auto_ = 0, effective_gain_ = 0;
  std::vector<std::string> violations_;
  uint64_t epoch_ = 0;  // bumped when buffers are taken back (STREAMOFF, REQBUFS, unplug)
  std::vector<std::shared_ptr<std::vector<uint8_t>>> retired_;  // memory of freed buffers
  std::jthread producer_;
};

}  // namespace toile::sim
