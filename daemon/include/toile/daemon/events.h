// What the daemon tells its watchers: every step of a scan, every change of a session's or a
// job's state, in order, each with an increasing id. The bus keeps the newest events so that a
// watcher that reconnects with the last id it saw misses none of them (within `keep`).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stop_token>
#include <string>
#include <vector>

namespace toile::daemon {

struct Event {
  uint64_t id = 0;   // 1, 2, 3, ...
  std::string type;  // "step", "session", "job", "estop"
  nlohmann::json data;
};

class EventBus {
 public:
  explicit EventBus(size_t keep = 100000) : keep_(keep) {}
  uint64_t Publish(std::string type, nlohmann::json data);
  // The events after `after` (the oldest `max` of them), waiting up to `timeout` for the first
  // one; empty on timeout, on `stop`, or once the bus is closed.
  std::vector<Event> Since(uint64_t after, std::chrono::milliseconds timeout,
                           std::stop_token stop = {}, size_t max = 1000) const;
  uint64_t last() const;
  // Wakes every waiter for good (the daemon is stopping).
  void Close();
  bool closed() const;

 private:
  size_t keep_;
  mutable std::mutex mutex_;
  mutable std::condition_variable_any changed_;
  std::deque<Event> events_;
  uint64_t last_ = 0;
  bool closed_ = false;
};

}  // namespace toile::daemon
