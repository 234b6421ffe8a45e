#include "toile/core/signals.h"

#include <pthread.h>

#include <condition_variable>
#include <mutex>

namespace toile {

SignalWatch::SignalWatch(std::initializer_list<int> others, std::function<void(int)> on_signal)
    : on_signal_(std::move(on_signal)) {
  sigemptyset(&signals_);
  sigaddset(&signals_, SIGINT);
  sigaddset(&signals_, SIGTERM);
  for (int s : others) sigaddset(&signals_, s);
  pthread_sigmask(SIG_BLOCK, &signals_, nullptr);
  thread_ = std::jthread([this](std::stop_token done) {
    while (!done.stop_requested()) {
      timespec wait{0, 100'000'000};  // the watch's own end is seen within 0.1 s
      const int signal = sigtimedwait(&signals_, nullptr, &wait);
      if (signal <= 0) continue;
      if (on_signal_) on_signal_(signal);
      if (signal == SIGINT || signal == SIGTERM) stop_.request_stop();
    }
  });
}

SignalWatch::~SignalWatch() {
  thread_.request_stop();
  thread_.join();
}

void SignalWatch::Wait() const {
  std::mutex mutex;
  std::condition_variable_any stopped;
  std::unique_lock lock(mutex);
  stopped.wait(lock, stop_.get_token(), [] { return false; });
}

}  // namespace toile
