// Raw sensor buffers as images, for the camera drivers: mono as one channel, Bayer RGGB
// debayered to RGB. `complete` turns false when the buffer holds less than the image needs.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "toile/core/image.h"

namespace toile::drivers {

template <typename T>
AnyImage DecodeRaw(const uint8_t* data, size_t size, int width, int height, size_t stride_bytes,
                   bool bayer, bool& complete) {
  Image<T> raw(width, height, 1, T{0});
  const size_t row_bytes = static_cast<size_t>(width) * sizeof(T);
  if (stride_bytes < row_bytes) stride_bytes = row_bytes;
  if (size < stride_bytes * (height - 1) + row_bytes) complete = false;
  for (int y = 0; y < height; ++y) {
    const size_t offset = stride_bytes * y;
    if (offset >= size) break;
    std::memcpy(raw.view().row(y), data + offset, std::min(row_bytes, size - offset));
  }
  if (!bayer) return raw;
  return Debayer(raw.view());
}

}  // namespace toile::drivers
