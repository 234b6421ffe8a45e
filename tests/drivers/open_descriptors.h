// The process's open file descriptors, counted: a driver reopened again and again must leave
// the same number behind.
#pragma once

#include <cstddef>
#include <filesystem>

namespace toile::testing {

inline size_t OpenDescriptors() {
  size_t n = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator("/proc/self/fd"))
    ++n;
  return n;
}

}  // namespace toile::testing
