// Image files: PNG and TIFF (8 and 16 bit, 1/3/4 channels, RGB order in memory), JPEG (read) and
// OpenEXR (named float channels, stored as half or float). Files are checked to be what their name
// says before decoding; writes go through WriteFileAtomic so a crash never leaves half a file.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "toile/core/error.h"
#include "toile/core/files.h"
#include "toile/core/image.h"

namespace toile {

enum class ImageFormat { kPng, kTiff, kExr, kJpeg };

}  // namespace toile

template <>
struct toile::EnumNames<toile::ImageFormat> {
  using F = toile::ImageFormat;
  static constexpr std::pair<F, std::string_view> kValues[] = {
      {F::kPng, "PNG"}, {F::kTiff, "TIFF"}, {F::kExr, "OpenEXR"}, {F::kJpeg, "JPEG"}};
};

namespace toile {

// The format named by the extension (.png, .tif/.tiff, .exr, .jpg/.jpeg), or an error naming
// the path.
Result<ImageFormat> FormatFromPath(const std::filesystem::path& path);

// Reads a PNG, TIFF, JPEG (read only: RTI captures come as JPEG) or EXR file. An EXR gives float
// pixels (channels R, G, B, A in that order when those are its channels; otherwise the file's
// order).
Result<AnyImage> ReadImage(const std::filesystem::path& path);

// Reads and requires the pixel type T; 8-bit data is not silently widened.
template <PixelType T>
Result<Image<T>> ReadImageAs(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(AnyImage any, ReadImage(path));
  if (auto* image = std::get_if<Image<T>>(&any)) return std::move(*image);
  return MakeError(ErrorCode::kInvalidArgument, "'{}' holds {} pixels, {} expected", path.string(),
                   ToString(DepthOf(any)), ToString(DepthOf<T>()));
}

// Writes 8- or 16-bit pixels as PNG or TIFF, chosen by the extension.
Status WriteImage(const std::filesystem::path& path, ConstImageView<uint8_t> image,
                  Durability durability = Durability::kFsync);
Status WriteImage(const std::filesystem::path& path, ConstImageView<uint16_t> image,
                  Durability durability = Durability::kFsync);
Status WriteImage(const std::filesystem::path& path, const AnyImage& image,
                  Durability durability = Durability::kFsync);

enum class ExrPixel { kHalf, kFloat };
// Pxr24 is lossless for half channels only (it rounds float to 24 bits); B44 is lossy.
enum class ExrCompression { kNone, kZip, kZips, kPiz, kRle, kPxr24, kB44 /* lossy, not offered */ };

}  // namespace toile

template <>
struct toile::EnumNames<toile::ExrCompression> {
  using C = toile::ExrCompression;
  static constexpr std::pair<C, std::string_view> kValues[] = {
      {C::kNone, "none"}, {C::kZip, "zip"},     {C::kZips, "zips"}, {C::kPiz, "piz"},
      {C::kRle, "rle"},   {C::kPxr24, "pxr24"}, {C::kB44, "b44"}};
};

namespace toile {

struct ExrWriteOptions {
  ExrPixel pixel = ExrPixel::kFloat;
  ExrCompression compression = ExrCompression::kZip;
  std::map<std::string, std::string> attributes;  // string attributes in the header
  Durability durability = Durability::kFsync;
};

// Writes the channels of `image` under `channel_names` (one per channel; default R, G, B, A or Y).
Status WriteExr(const std::filesystem::path& path, ConstImageView<float> image,
                const std::vector<std::string>& channel_names = {},
                const ExrWriteOptions& options = {});

struct ExrImage {
  Image<float> pixels;
  std::vector<std::string> channel_names;         // one per channel of `pixels`
  std::map<std::string, std::string> attributes;  // the header's string attributes
};

// Reads every channel of an EXR file, or only `channels` in the order given (an error names
// a channel the file lacks).
Result<ExrImage> ReadExr(const std::filesystem::path& path,
                         const std::vector<std::string>& channels = {});
// The same from bytes already read (`path` names them in errors), e.g. after checking a checksum.
Result<ExrImage> DecodeExr(const std::vector<uint8_t>& bytes, const std::filesystem::path& path,
                           const std::vector<std::string>& channels = {});

// One channel of an EXR file taken from channel `channel` of `image`; the planes of one file
// may come from different images of the same size.
struct ExrPlane {
  std::string name;
  ConstImageView<float> image;
  int channel = 0;
};

// Writes any number of named channels (more than an Image holds, e.g. a 3D map's five).
Status WriteExrPlanes(const std::filesystem::path& path, const std::vector<ExrPlane>& planes,
                      const ExrWriteOptions& options = {});
Result<std::vector<uint8_t>> EncodeExrPlanes(const std::vector<ExrPlane>& planes,
                                             const ExrWriteOptions& options = {});

// Encodes to bytes without touching the disk (for size measurements and custom sinks).
Result<std::vector<uint8_t>> EncodeExr(ConstImageView<float> image,
                                       const std::vector<std::string>& channel_names,
                                       const ExrWriteOptions& options = {});

}  // namespace toile
