// Raw camera buffers as the V4L2 and GigE Vision drivers decode them: whatever the buffer's
// size and the stride the device claims, the frame has the size asked for, and is marked
// incomplete when the buffer is short. Sizes are bounded as the drivers bound them first.
#include "frame_decode.h"
#include "fuzz.h"

using toile::fuzz::Require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 6) return 0;
  const int width = 1 + data[0] % 64, height = 1 + data[1] % 64;
  const size_t stride = size_t(data[2]) * 2 + (data[3] << 8);
  const bool bayer = data[4] & 1, wide = data[4] & 2;
  data += 6, size -= 6;
  bool complete = true;
  const toile::AnyImage image =
      wide ? toile::drivers::DecodeRaw<uint16_t>(data, size, width, height, stride, bayer, complete)
           : toile::drivers::DecodeRaw<uint8_t>(data, size, width, height, stride, bayer, complete);
  Require(toile::WidthOf(image) == width && toile::HeightOf(image) == height, "the size asked for");
  Require(toile::ChannelsOf(image) == (bayer ? 3 : 1), "mono or debayered RGB");
  const size_t row = size_t(width) * (wide ? 2 : 1);
  const size_t needed = std::max(stride, row) * (height - 1) + row;
  Require(complete == (size >= needed), "a short buffer is marked incomplete");
  return 0;
}
