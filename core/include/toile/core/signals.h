// Signals taken by a thread of their own, so that no device's, server's or worker's thread is
// interrupted by one. SIGINT and SIGTERM request the stop (`stop_token()`): the work finishes the
// frame or the step under way. The other signals asked for go to a handler (toiled: SIGUSR1
// pauses, SIGUSR2 resumes).
#pragma once

#include <csignal>
#include <functional>
#include <initializer_list>
#include <stop_token>
#include <thread>

namespace toile {

class SignalWatch {
 public:
  // Blocks SIGINT, SIGTERM and `others` in the calling thread, which every thread it starts
  // afterwards inherits: construct it in main before any other thread starts. `on_signal` is
  // called on the watch's thread with each signal taken, SIGINT and SIGTERM included (before the
  // stop is requested); it may be empty.
  explicit SignalWatch(std::initializer_list<int> others = {},
                       std::function<void(int)> on_signal = {});
  ~SignalWatch();
  SignalWatch(const SignalWatch&) = delete;
  SignalWatch& operator=(const SignalWatch&) = delete;

  std::stop_token stop_token() const { return stop_.get_token(); }
  // Blocks until SIGINT or SIGTERM (or RequestStop).
  void Wait() const;
  void RequestStop() { stop_.request_stop(); }

 private:
  sigset_t signals_{};
  std::stop_source stop_;
  std::function<void(int)> on_signal_;
  std::jthread thread_;
};

}  // namespace toile
