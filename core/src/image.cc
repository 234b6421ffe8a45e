#include "toile/core/image.h"

namespace toile {

std::string_view ToString(PixelDepth depth) {
  switch (depth) {
    case PixelDepth::kU8: return "u8";
    case PixelDepth::kU16: return "u16";
    case PixelDepth::kF32: return "f32";
  }
  return "?";
}

PixelDepth DepthOf(const AnyImage& image) {
  return std::visit([](const auto& im) { return DepthOf<typename std::decay_t<decltype(im)>::value_type>(); },
                    image);
}

int WidthOf(const AnyImage& image) {
  return std::visit([](const auto& im) { return im.width(); }, image);
}
int HeightOf(const AnyImage& image) {
  return std::visit([](const auto& im) { return im.height(); }, image);
}
int ChannelsOf(const AnyImage& image) {
  return std::visit([](const auto& im) { return im.channels(); }, image);
}

}  // namespace toile
