// What the Modbus arm driver and its simulator share: timeouts in milliseconds, and register
// writes and reads grouped into runs of consecutive addresses (one request per run).
#pragma once

#include <modbus/modbus.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace toile::drivers {

enum class TimeoutKind { kResponse, kByte, kIndication };

inline void SetTimeout(modbus_t* ctx, TimeoutKind kind, double ms) {
  const auto us = static_cast<uint64_t>(ms * 1000);
  const auto sec = static_cast<uint32_t>(us / 1000000);
  const auto usec = static_cast<uint32_t>(us % 1000000);
  switch (kind) {
    case TimeoutKind::kResponse:
      modbus_set_response_timeout(ctx, sec, usec);
      break;
    case TimeoutKind::kByte:
      modbus_set_byte_timeout(ctx, sec, usec);
      break;
    case TimeoutKind::kIndication:
      modbus_set_indication_timeout(ctx, sec, usec);
      break;
  }
}

struct RegisterRun {
  int start = 0;
  std::vector<uint16_t> values;
};

// (address, value) pairs as runs of consecutive addresses, in address order; at most 120
// registers a run (Modbus allows 123 in a write).
inline std::vector<RegisterRun> ContiguousRuns(std::vector<std::pair<int, uint16_t>> values) {
  std::sort(values.begin(), values.end());
  std::vector<RegisterRun> runs;
  for (const auto& [address, value] : values) {
    if (runs.empty() ||
        address != runs.back().start + static_cast<int>(runs.back().values.size()) ||
        runs.back().values.size() >= 120) {
      runs.push_back({address, {}});
    }
    runs.back().values.push_back(value);
  }
  return runs;
}

inline uint16_t RunValue(const std::vector<RegisterRun>& runs, int address) {
  for (const auto& run : runs) {
    if (address >= run.start && address < run.start + static_cast<int>(run.values.size())) {
      return run.values[address - run.start];
    }
  }
  return 0;
}

}  // namespace toile::drivers
