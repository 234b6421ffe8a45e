// Small statistics the calibration stages share.
#pragma once

#include <algorithm>
#include <vector>

namespace toile::calibration {

// The median (the upper one of an even count); 0 for none.
inline double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

}  // namespace toile::calibration
