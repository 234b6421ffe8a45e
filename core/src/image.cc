#include "toile/core/image.h"

#include <opencv2/imgproc.hpp>

namespace toile {

Status CheckImageSize(int64_t width, int64_t height, int64_t channels, size_t element) {
  if (width < 0 || height < 0)
    return MakeError(ErrorCode::kInvalidArgument, "an image of {} x {} pixels: sizes are >= 0",
                     width, height);
  if (channels < 1 || channels > kMaxImageChannels)
    return MakeError(ErrorCode::kInvalidArgument, "an image of {} channels: 1 to {}", channels,
                     kMaxImageChannels);
  // Each factor is below 2^31 and the limit below 2^33: the checks cannot overflow.
  const uint64_t limit = kMaxImageBytes / element / uint64_t(channels);
  if (width != 0 && uint64_t(height) > limit / uint64_t(width))
    return MakeError(ErrorCode::kInvalidArgument,
                     "an image of {} x {} x {} samples is over the {} GiB that Toile allocates",
                     width, height, channels, kMaxImageBytes >> 30);
  return Ok();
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
  return IsBayerFormat(pixel_format) ? ColourLayout::kMosaic : ColourLayout::kGrey;
}

bool IsBayerFormat(std::string_view pixel_format) { return pixel_format.starts_with("Bayer"); }

namespace {

template <PixelType T>
Image<T> DebayerRggb(ConstImageView<T> mosaic) {
  Image<T> rgb(mosaic.width(), mosaic.height(), 3);
  cv::Mat out = ToMat(rgb);
  // OpenCV names Bayer patterns by the second row's second and third pixels: RGGB is "BG".
  cv::cvtColor(ToMat(mosaic), out, cv::COLOR_BayerBG2RGB);
  return rgb;
}

}  // namespace

Image<uint8_t> Debayer(ConstImageView<uint8_t> mosaic) { return DebayerRggb(mosaic); }
Image<uint16_t> Debayer(ConstImageView<uint16_t> mosaic) { return DebayerRggb(mosaic); }

}  // namespace toile
