#include "toile/daemon/events.h"

namespace toile::daemon {

uint64_t EventBus::Publish(std::string type, nlohmann::json data) {
  uint64_t id = 0;
  {
    std::lock_guard lock(mutex_);
    id = ++last_;
    events_.push_back({id, std::move(type), std::move(data)});
    while (events_.size() > keep_) events_.pop_front();
  }
  changed_.notify_all();
  return id;
}

std::vector<Event> EventBus::Since(uint64_t after, std::chrono::milliseconds timeout,
                                   std::stop_token stop, size_t max) const {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, stop, timeout, [&] { return closed_ || last_ > after; });
  std::vector<Event> out;
  // Ids are consecutive: the first one after `after` is found by position.
  const uint64_t first = events_.empty() ? 0 : events_.front().id;
  const size_t from = after < first ? 0 : size_t(after - first + 1);
  for (size_t i = from; i < events_.size() && out.size() < max; ++i) out.push_back(events_[i]);
  return out;
}

uint64_t EventBus::last() const {
  std::lock_guard lock(mutex_);
  return last_;
}

void EventBus::Close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  changed_.notify_all();
}

bool EventBus::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

}  // namespace toile::daemon
