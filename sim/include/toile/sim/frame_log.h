// What a simulated camera rendered for each frame it sent, by the frame's id (a GigE block id,
// a V4L2 sequence number), so that tests check a driver delivered each frame intact and paired
// with the pattern that was shown.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>

#include "toile/core/image.h"

namespace toile::sim {

struct RenderedFrame {
  std::optional<int> pattern;  // what the projector showed
  AnyImage image;              // what was sent, before any encoding
  double exposure_us = 0;      // what it was exposed for
};

class FrameLog {
 public:
  explicit FrameLog(size_t kept = 4096) : kept_(kept) {}
  void Add(uint32_t id, RenderedFrame frame);
  // A copy of what was rendered for frame `id` (the last `kept` frames are known).
  std::optional<RenderedFrame> Find(uint32_t id) const;
  uint64_t count() const;

 private:
  size_t kept_;
  mutable std::mutex mutex_;
  std::map<uint32_t, RenderedFrame> frames_;
  std::deque<uint32_t> order_;  // ids, oldest first (they may wrap)
  uint64_t count_ = 0;
};

}  // namespace toile::sim
