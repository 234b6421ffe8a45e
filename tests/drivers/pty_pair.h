// A socat pty pair: two linked serial devices, one for the arm's controller and one for the
// driver, for as long as the object lives.
#pragma once

#include <fmt/format.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <filesystem>
#include <thread>

extern char** environ;

namespace toile::testing {

class PtyPair {
 public:
  explicit PtyPair(const std::filesystem::path& dir) : a_(dir / "arm"), b_(dir / "ctl") {
    const std::string left = fmt::format("pty,raw,echo=0,link={}", a_.string());
    const std::string right = fmt::format("pty,raw,echo=0,link={}", b_.string());
    const char* argv[] = {"socat", left.c_str(), right.c_str(), nullptr};
    if (posix_spawnp(&pid_, "socat", nullptr, nullptr, const_cast<char**>(argv), environ) != 0)
      pid_ = 0;
    for (int i = 0; i < 200 && pid_ && !ok(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ~PtyPair() {
    if (pid_) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  PtyPair(const PtyPair&) = delete;
  PtyPair& operator=(const PtyPair&) = delete;

  bool ok() const { return pid_ && std::filesystem::exists(a_) && std::filesystem::exists(b_); }
  const std::filesystem::path& arm_end() const { return a_; }
  const std::filesystem::path& controller_end() const { return b_; }

 private:
  std::filesystem::path a_, b_;
  pid_t pid_ = 0;
};

}  // namespace toile::testing
