#include "toile/core/image.h"

#include <sys/mman.h>

namespace toile {
namespace {
constexpr size_t kHugePage = size_t(2) << 20;
constexpr size_t kHugeFrom = 2 * kHugePage;  // smaller buffers stay in ordinary pages
}  // namespace

void* AllocatePixels(size_t bytes) {
  if (bytes < kHugeFrom) return ::operator new[](bytes, std::align_val_t(64));
  void* p = ::operator new[](bytes, std::align_val_t(kHugePage));
  (void)madvise(p, bytes, MADV_HUGEPAGE);  // advice: without it, ordinary pages
  return p;
}

void FreePixels(void* p, size_t bytes) {
  ::operator delete[](p, std::align_val_t(bytes < kHugeFrom ? 64 : kHugePage));
}

std::string_view ToString(PixelDepth depth) {
  switch (depth) {
    case PixelDepth::kU8:
      return "u8";
    case PixelDepth::kU16:
      return "u16";
    case PixelDepth::kF32:
      return "f32";
  }
  return "?";
}

PixelDepth DepthOf(const AnyImage& image) {
  return std::visit(
      [](const auto& im) { return DepthOf<typename std::decay_t<decltype(im)>::value_type>(); },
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

Image<float> FloatOf(const AnyImage& image) {
  return std::visit(
      [](const auto& im) {
        Image<float> out(im.width(), im.height(), im.channels());
        for (int y = 0; y < im.height(); ++y)
          for (int x = 0; x < im.width(); ++x)
            for (int c = 0; c < im.channels(); ++c) out(x, y, c) = float(im(x, y, c));
        return out;
      },
      image);
}

ColourLayout ColourLayoutOf(const AnyImage& image, std::string_view pixel_format) {
  if (ChannelsOf(image) == 3) return ColourLayout::kRgb;
  return pixel_format.starts_with("Bayer") ? ColourLayout::kMosaic : ColourLayout::kGrey;
}

}  // namespace toile
