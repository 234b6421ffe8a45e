#include "toile/sim/frame_log.h"

namespace toile::sim {

void FrameLog::Add(uint32_t id, RenderedFrame frame) {
  std::lock_guard lock(mutex_);
  ++count_;
  if (!frames_.contains(id)) order_.push_back(id);
  frames_[id] = std::move(frame);
  if (order_.size() > kept_) {
    frames_.erase(order_.front());
    order_.pop_front();
  }
}

std::optional<RenderedFrame> FrameLog::Find(uint32_t id) const {
  std::lock_guard lock(mutex_);
  auto it = frames_.find(id);
  if (it == frames_.end()) return std::nullopt;
  return RenderedFrame{
      it->second.pattern,
      std::visit([](const auto& image) -> AnyImage { return image.Clone(); }, it->second.image),
      it->second.exposure_us};
}

uint64_t FrameLog::count() const {
  std::lock_guard lock(mutex_);
  return count_;
}

}  // namespace toile::sim
