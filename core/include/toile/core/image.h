// Image containers: Image<T> owns a contiguous, pixel-interleaved buffer; ImageView<T> is a
// non-owning strided view (ImageView<const T> for read-only). T is uint8_t, uint16_t or float,
// with 1 to 4 channels. Both convert to cv::Mat without copying.
#pragma once

#include <algorithm>
#include <cassert>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <opencv2/core/mat.hpp>
#include <span>
#include <type_traits>
#include <variant>

#include "toile/core/error.h"

namespace toile {

template <typename T>
concept PixelType = std::same_as<T, uint8_t> || std::same_as<T, uint16_t> || std::same_as<T, float>;

enum class PixelDepth { kU8, kU16, kF32 };

}  // namespace toile

template <>
struct toile::EnumNames<toile::PixelDepth> {
  static constexpr std::pair<toile::PixelDepth, std::string_view> kValues[] = {
      {toile::PixelDepth::kU8, "u8"},
      {toile::PixelDepth::kU16, "u16"},
      {toile::PixelDepth::kF32, "f32"}};
};

namespace toile {

template <PixelType T>
constexpr PixelDepth DepthOf() {
  if constexpr (std::same_as<T, uint8_t>)
    return PixelDepth::kU8;
  else if constexpr (std::same_as<T, uint16_t>)
    return PixelDepth::kU16;
  else
    return PixelDepth::kF32;
}

template <PixelType T>
constexpr int CvDepthOf() {
  if constexpr (std::same_as<T, uint8_t>)
    return CV_8U;
  else if constexpr (std::same_as<T, uint16_t>)
    return CV_16U;
  else
    return CV_32F;
}

inline std::string_view ToString(PixelDepth depth) { return EnumToString(depth); }

constexpr int kMaxChannels = 4;  // of an image file or a cv::Mat
// What an Image in memory may have: stages keep more than a file's channels in one image (the
// localisation's five, an RTI capture's one per light), but never this many.
constexpr int kMaxImageChannels = 1024;
// The largest image Toile allocates: 4 GiB (a 16-bit RGBA frame of 536 megapixels). Sizes read
// from files and devices are checked against it before anything is allocated.
constexpr uint64_t kMaxImageBytes = uint64_t(4) << 30;

// Ok when a width x height x channels image of `element` bytes a sample can be allocated:
// non-negative sizes, 1 to kMaxImageChannels channels, at most kMaxImageBytes (no overflow).
Status CheckImageSize(int64_t width, int64_t height, int64_t channels, size_t element);

// A view onto width x height pixels of `channels` interleaved values, rows `row_stride`
// elements apart (row_stride >= width * channels).
template <typename T>
requires PixelType<std::remove_const_t<T>>
class ImageView {
 public:
  using Value = std::remove_const_t<T>;

  ImageView() = default;
  ImageView(T* data, int width, int height, int channels, std::ptrdiff_t row_stride)
      : data_(data), width_(width), height_(height), channels_(channels), row_stride_(row_stride) {
    assert(width >= 0 && height >= 0 && channels >= 1 && channels <= kMaxChannels);
    assert(row_stride >= static_cast<std::ptrdiff_t>(width) * channels);
  }
  ImageView(T* data, int width, int height, int channels)
      : ImageView(data, width, height, channels, static_cast<std::ptrdiff_t>(width) * channels) {}

  // A mutable view converts to a read-only one.
  operator ImageView<const Value>() const requires(!std::is_const_v<T>) {
    return ImageView<const Value>(data_, width_, height_, channels_, row_stride_);
  }

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  std::ptrdiff_t row_stride() const { return row_stride_; }
  bool empty() const { return width_ == 0 || height_ == 0; }
  bool contiguous() const { return row_stride_ == static_cast<std::ptrdiff_t>(width_) * channels_; }
  size_t pixel_count() const { return static_cast<size_t>(width_) * height_; }

  T* data() const { return data_; }
  T* row(int y) const { return data_ + y * row_stride_; }
  T* pixel(int x, int y) const { return row(y) + static_cast<std::ptrdiff_t>(x) * channels_; }
  T& operator()(int x, int y, int c = 0) const { return pixel(x, y)[c]; }
  std::span<T> row_span(int y) const { return {row(y), static_cast<size_t>(width_) * channels_}; }

  // The sub-rectangle [x, x + w) x [y, y + h), sharing the pixels.
  ImageView Crop(int x, int y, int w, int h) const {
    assert(x >= 0 && y >= 0 && w >= 0 && h >= 0 && x + w <= width_ && y + h <= height_);
    return ImageView(pixel(x, y), w, h, channels_, row_stride_);
  }

 private:
  T* data_ = nullptr;
  int width_ = 0;
  int height_ = 0;
  int channels_ = 1;
  std::ptrdiff_t row_stride_ = 0;
};

template <PixelType T>
using ConstImageView = ImageView<const T>;

// An owning image: contiguous rows, pixel-interleaved channels, 64-byte aligned.
// Copying is explicit (Clone) because images are large.
template <PixelType T>
class Image {
 public:
  using value_type = T;

  Image() = default;
  // Sizes the code chose itself; ones that come from outside (a file's header, a camera's
  // frame) go through Allocate, which says what is wrong instead. A size that breaks
  // CheckImageSize throws std::length_error (never a silent overflow in a Release build).
  Image(int width, int height, int channels = 1) {
    if (Status valid = CheckImageSize(width, height, channels, sizeof(T)); !valid)
      throw std::length_error(valid.error().message());
    Reserve(width, height, channels);
  }
  // An image of a size from outside: kInvalidArgument when it is negative, has no channels or
  // more than kMaxImageChannels, or is over kMaxImageBytes.
  static Result<Image> Allocate(int width, int height, int channels) {
    TOILE_RETURN_IF_ERROR(CheckImageSize(width, height, channels, sizeof(T)));
    Image image;
    image.Reserve(width, height, channels);
    return image;
  }
  Image(int width, int height, int channels, T fill) : Image(width, height, channels) {
    std::fill(data_.get(), data_.get() + size(), fill);
  }
  Image(Image&&) noexcept = default;
  Image& operator=(Image&&) noexcept = default;
  Image(const Image&) = delete;
  Image& operator=(const Image&) = delete;

  static Image CopyOf(ConstImageView<T> view) {
    Image image(view.width(), view.height(), view.channels());
    for (int y = 0; y < view.height(); ++y) {
      std::copy(view.row(y), view.row(y) + static_cast<size_t>(view.width()) * view.channels(),
                image.view().row(y));
    }
    return image;
  }
  Image Clone() const { return CopyOf(view()); }

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  bool empty() const { return width_ == 0 || height_ == 0; }
  size_t size() const { return static_cast<size_t>(width_) * height_ * channels_; }
  size_t pixel_count() const { return static_cast<size_t>(width_) * height_; }
  size_t bytes() const { return size() * sizeof(T); }

  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  std::span<T> values() { return {data_.get(), size()}; }
  std::span<const T> values() const { return {data_.get(), size()}; }
  T& operator()(int x, int y, int c = 0) { return view()(x, y, c); }
  const T& operator()(int x, int y, int c = 0) const { return view()(x, y, c); }

  ImageView<T> view() { return ImageView<T>(data_.get(), width_, height_, channels_); }
  ConstImageView<T> view() const {
    return ConstImageView<T>(data_.get(), width_, height_, channels_);
  }
  operator ImageView<T>() { return view(); }
  operator ConstImageView<T>() const { return view(); }

 private:
  struct AlignedDelete {
    void operator()(T* p) const { ::operator delete[](p, std::align_val_t(64)); }
  };
  void Reserve(int width, int height, int channels) {
    width_ = width;
    height_ = height;
    channels_ = channels;
    data_.reset(static_cast<T*>(
        ::operator new[](std::max<size_t>(size(), 1) * sizeof(T), std::align_val_t(64))));
  }

  std::unique_ptr<T[], AlignedDelete> data_;
  int width_ = 0;
  int height_ = 0;
  int channels_ = 1;
};

// One channel, the mean of the view's channels (rounded for integer pixels); a copy when the
// view has one channel already.
template <PixelType T>
Image<T> MeanOfChannels(ConstImageView<T> view) {
  if (view.channels() == 1) return Image<T>::CopyOf(view);
  Image<T> mean(view.width(), view.height(), 1);
  const int c = view.channels();
  for (int y = 0; y < view.height(); ++y) {
    const T* in = view.row(y);
    T* out = mean.view().row(y);
    for (int x = 0; x < view.width(); ++x) {
      if constexpr (std::same_as<T, float>) {
        float sum = 0;
        for (int k = 0; k < c; ++k) sum += in[x * c + k];
        out[x] = sum / c;
      } else {
        uint32_t sum = 0;
        for (int k = 0; k < c; ++k) sum += in[x * c + k];
        out[x] = static_cast<T>((sum + c / 2) / c);
      }
    }
  }
  return mean;
}

// An image of any supported depth, as frames and files carry them.
using AnyImage = std::variant<Image<uint8_t>, Image<uint16_t>, Image<float>>;

PixelDepth DepthOf(const AnyImage& image);
int WidthOf(const AnyImage& image);
int HeightOf(const AnyImage& image);
int ChannelsOf(const AnyImage& image);
// A frame as float, its channels kept.
Image<float> FloatOf(const AnyImage& image);

// How a camera frame's pixels give colours: three channels (R, G, B), a BayerRG mosaic in one
// channel (R G / G B: colour (x & 1) + (y & 1)), or one grey channel. `pixel_format` is the
// camera's (the recording's events carry it).
enum class ColourLayout { kRgb, kMosaic, kGrey };
ColourLayout ColourLayoutOf(const AnyImage& image, std::string_view pixel_format);
// Whether a camera's frames come through an RGGB colour filter (one colour sampled per pixel),
// whatever the driver made of them: a one-channel mosaic, or RGB interpolated from it.
bool IsBayerFormat(std::string_view pixel_format);

// An RGGB mosaic as RGB, by bilinear interpolation of each colour from its neighbours
// (OpenCV's), as camera drivers deliver Bayer frames. Each pixel keeps its own sample, but for
// the image's one-pixel border, which is copied from the next row or column in.
Image<uint8_t> Debayer(ConstImageView<uint8_t> mosaic);
Image<uint16_t> Debayer(ConstImageView<uint16_t> mosaic);
// The RGGB mosaic an RGB frame of a Bayer camera holds: at each pixel the colour its filter
// passes, which is the sensor's sample there (what Debayer interpolated is dropped).
template <PixelType T>
Image<T> SampledMosaic(ConstImageView<T> rgb) {
  Image<T> out(rgb.width(), rgb.height(), 1);
  for (int y = 0; y < rgb.height(); ++y) {
    const T* in = rgb.row(y);
    T* row = out.view().row(y);
    for (int x = 0; x < rgb.width(); ++x) row[x] = in[x * rgb.channels() + (x & 1) + (y & 1)];
  }
  return out;
}

// cv::Mat over the same pixels (no copy). cv::Mat has no read-only flavour: a Mat made from a
// const view must not be written through.
template <typename T>
cv::Mat ToMat(ImageView<T> view) {
  using V = std::remove_const_t<T>;
  return cv::Mat(view.height(), view.width(), CV_MAKETYPE(CvDepthOf<V>(), view.channels()),
                 const_cast<V*>(view.data()), static_cast<size_t>(view.row_stride()) * sizeof(V));
}
template <PixelType T>
cv::Mat ToMat(Image<T>& image) {
  return ToMat(image.view());
}
template <PixelType T>
cv::Mat ToMat(const Image<T>& image) {
  return ToMat(image.view());
}

// A view onto a cv::Mat's pixels (no copy); an error if its depth or channel count do not fit.
template <PixelType T>
Result<ImageView<T>> ViewOf(const cv::Mat& mat) {
  if (mat.dims != 2 || mat.depth() != CvDepthOf<T>() || mat.channels() < 1 ||
      mat.channels() > kMaxChannels || mat.step[0] % sizeof(T) != 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "cv::Mat of type {} ({} dims) cannot be viewed as {} with 1-4 channels",
                     mat.type(), mat.dims, ToString(DepthOf<T>()));
  }
  return ImageView<T>(reinterpret_cast<T*>(mat.data), mat.cols, mat.rows, mat.channels(),
                      static_cast<std::ptrdiff_t>(mat.step[0] / sizeof(T)));
}

// A copy of a cv::Mat (any layout) as an owning image.
template <PixelType T>
Result<Image<T>> CopyFromMat(const cv::Mat& mat) {
  auto view = ViewOf<T>(mat);
  if (!view) return std::unexpected(view.error());
  return Image<T>::CopyOf(*view);
}

// Bilinear interpolation of one channel at (x, y) (pixel centres at integers), clamped to the
// image.
inline float BilinearSample(const Image<float>& image, double x, double y, int channel) {
  x = std::clamp(x, 0.0, double(image.width() - 1));
  y = std::clamp(y, 0.0, double(image.height() - 1));
  const int x0 = std::min(int(x), image.width() - 2 < 0 ? 0 : image.width() - 2);
  const int y0 = std::min(int(y), image.height() - 2 < 0 ? 0 : image.height() - 2);
  const int x1 = std::min(x0 + 1, image.width() - 1), y1 = std::min(y0 + 1, image.height() - 1);
  const double fx = x - x0, fy = y - y0;
  const auto v = [&](int xx, int yy) { return double(image(xx, yy, channel)); };
  return static_cast<float>((1 - fy) * ((1 - fx) * v(x0, y0) + fx * v(x1, y0)) +
                            fy * ((1 - fx) * v(x0, y1) + fx * v(x1, y1)));
}

}  // namespace toile
