// An LD_PRELOAD shim that fails one file-system call, for the fault-injection tests: the k-th
// call of one kind on a path under a folder fails once with the errno given, every other call
// goes through. Configured by the environment:
//   TOILE_FAIL_IO="write:7:ENOSPC"   the call (open, write, fsync, fdatasync, rename), k, errno
//   TOILE_FAIL_IO_UNDER=/tmp/x/s     only paths under this folder are counted
//   TOILE_FAIL_IO=count              nothing fails; at exit, the calls of each kind are written
//                                    to stderr ("fail_io: counted open 12 write 340 ..."), so
//                                    that a sweep knows how far k goes
// When the call fails it writes a line to stderr, so that a test sees it happened.
#include <dlfcn.h>
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

struct Plan {
  std::string call, under;
  long k = 0;
  int error = 0;
  bool armed = false;     // one call fails
  bool counting = false;  // every call is counted, none fails
};

// The calls the shim knows, in the order of the count's line.
constexpr const char* kCalls[] = {"open", "write", "fsync", "fdatasync", "rename"};
constexpr int kCallCount = 5;

const Plan& ThePlan() {
  static const Plan plan = [] {
    Plan p;
    const char* spec = std::getenv("TOILE_FAIL_IO");
    const char* under = std::getenv("TOILE_FAIL_IO_UNDER");
    if (!spec || !under) return p;
    const std::string s = spec;
    p.under = under;
    if (s == "count") {
      p.counting = true;
      return p;
    }
    const size_t a = s.find(':'), b = s.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) return p;
    p.call = s.substr(0, a);
    p.k = std::atol(s.substr(a + 1, b - a - 1).c_str());
    const std::string name = s.substr(b + 1);
    p.error = name == "ENOSPC" ? ENOSPC : name == "EIO" ? EIO : name == "EMFILE" ? EMFILE : EIO;
    p.armed = p.k > 0;
    return p;
  }();
  return plan;
}

std::atomic<long> counted{0};
std::atomic<long> counts[kCallCount];

int CallIndex(const char* call) {
  for (int i = 0; i < kCallCount; ++i)
    if (std::strcmp(kCalls[i], call) == 0) return i;
  return 0;
}

// The count's line, written when the process exits normally.
__attribute__((destructor)) void WriteCounts() {
  if (!ThePlan().counting) return;
  std::fprintf(stderr, "fail_io: counted");
  for (int i = 0; i < kCallCount; ++i) std::fprintf(stderr, " %s %ld", kCalls[i], counts[i].load());
  std::fprintf(stderr, "\n");
}

bool Under(const char* path) {
  const Plan& p = ThePlan();
  return path && std::strncmp(path, p.under.c_str(), p.under.size()) == 0;
}

bool FdUnder(int fd) {
  char link[64], target[4096];
  std::snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  const ssize_t n = readlink(link, target, sizeof target - 1);
  if (n <= 0) return false;
  target[n] = 0;
  return Under(target);
}

// True when this call is the one to fail (errno is then set).
bool Fails(const char* call, bool under) {
  const Plan& p = ThePlan();
  if (p.counting && under) ++counts[CallIndex(call)];
  if (!p.armed || !under || p.call != call) return false;
  if (++counted != p.k) return false;
  std::fprintf(stderr, "fail_io: %s call %ld fails with %s\n", call, p.k, std::strerror(p.error));
  errno = p.error;
  return true;
}

// Whether a call on a descriptor is worth resolving its path (a readlink) for.
bool Watched(const char* call) {
  const Plan& p = ThePlan();
  return p.counting || (p.armed && p.call == call);
}

template <typename F>
F Next(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

}  // namespace

extern "C" {

ssize_t write(int fd, const void* data, size_t size) {
  static auto next = Next<ssize_t (*)(int, const void*, size_t)>("write");
  if (fd > 2 && Watched("write") && Fails("write", FdUnder(fd))) return -1;
  return next(fd, data, size);
}

int fsync(int fd) {
  static auto next = Next<int (*)(int)>("fsync");
  if (Watched("fsync") && Fails("fsync", FdUnder(fd))) return -1;
  return next(fd);
}

int fdatasync(int fd) {
  static auto next = Next<int (*)(int)>("fdatasync");
  if (Watched("fdatasync") && Fails("fdatasync", FdUnder(fd))) return -1;
  return next(fd);
}

int rename(const char* from, const char* to) {
  static auto next = Next<int (*)(const char*, const char*)>("rename");
  if (Fails("rename", Under(to))) return -1;
  return next(from, to);
}

// open and open64 are two symbols of one call; the mode is there only when a file is made.
#define TOILE_FAIL_IO_OPEN(name)                                    \
  int name(const char* path, int flags, ...) {                      \
    static auto next = Next<int (*)(const char*, int, ...)>(#name); \
    mode_t mode = 0;                                                \
    if (flags & (O_CREAT | O_TMPFILE)) {                            \
      va_list args;                                                 \
      va_start(args, flags);                                        \
      mode = va_arg(args, mode_t);                                  \
      va_end(args);                                                 \
    }                                                               \
    if (Fails("open", Under(path))) return -1;                      \
    return next(path, flags, mode);                                 \
  }

TOILE_FAIL_IO_OPEN(open)
TOILE_FAIL_IO_OPEN(open64)

}  // extern "C"
