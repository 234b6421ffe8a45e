#include "toile/core/image_io.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>

#include <algorithm>
#include <cstring>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "toile/core/log.h"

namespace toile {
namespace {

constexpr uint8_t kPngMagic[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
constexpr uint8_t kTiffMagicLe[] = {'I', 'I', 42, 0};
constexpr uint8_t kTiffMagicBe[] = {'M', 'M', 0, 42};
constexpr uint8_t kExrMagic[] = {0x76, 0x2f, 0x31, 0x01};
constexpr uint8_t kJpegMagic[] = {0xff, 0xd8, 0xff};

bool StartsWith(const std::vector<uint8_t>& bytes, std::span<const uint8_t> magic) {
  return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
}

Status CheckMagic(const std::filesystem::path& path, const std::vector<uint8_t>& bytes,
                  ImageFormat format) {
  bool ok = false;
  switch (format) {
    case ImageFormat::kPng:
      ok = StartsWith(bytes, kPngMagic);
      break;
    case ImageFormat::kTiff:
      ok = StartsWith(bytes, kTiffMagicLe) || StartsWith(bytes, kTiffMagicBe);
      break;
    case ImageFormat::kExr:
      ok = StartsWith(bytes, kExrMagic);
      break;
    case ImageFormat::kJpeg:
      ok = StartsWith(bytes, kJpegMagic);
      break;
  }
  if (!ok) {
    return MakeError(ErrorCode::kCorrupt, "'{}' is not a {} file ({} bytes, wrong signature)",
                     path.string(), EnumToString(format), bytes.size());
  }
  return Ok();
}

uint32_t BigEndian32(const std::vector<uint8_t>& bytes, size_t at) {
  return uint32_t(bytes[at]) << 24 | uint32_t(bytes[at + 1]) << 16 | uint32_t(bytes[at + 2]) << 8 |
         bytes[at + 3];
}

uint32_t Tiff32(const std::vector<uint8_t>& bytes, size_t at, bool little) {
  return little ? uint32_t(bytes[at]) | uint32_t(bytes[at + 1]) << 8 |
                      uint32_t(bytes[at + 2]) << 16 | uint32_t(bytes[at + 3]) << 24
                : BigEndian32(bytes, at);
}
uint16_t Tiff16(const std::vector<uint8_t>& bytes, size_t at, bool little) {
  return little ? uint16_t(bytes[at] | bytes[at + 1] << 8)
                : uint16_t(bytes[at] << 8 | bytes[at + 1]);
}

// A JPEG's frame header (SOF0-SOF15 but DHT, JPG and DAC): height, width and components, found
// by walking the marker segments. False when the stream ends first.
bool JpegFrameSize(const std::vector<uint8_t>& bytes, int64_t& width, int64_t& height,
                   int64_t& samples) {
  size_t at = 2;
  while (at + 4 <= bytes.size()) {
    if (bytes[at] != 0xff) return false;
    const uint8_t marker = bytes[at + 1];
    if (marker == 0xff) {  // fill byte
      ++at;
      continue;
    }
    const size_t length = size_t(bytes[at + 2]) << 8 | bytes[at + 3];
    const bool frame =
        marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
    if (frame) {
      if (at + 10 > bytes.size() || length < 8) return false;
      height = int64_t(bytes[at + 5]) << 8 | bytes[at + 6];
      width = int64_t(bytes[at + 7]) << 8 | bytes[at + 8];
      samples = bytes[at + 9];
      return true;
    }
    if (marker == 0xda || length < 2) return false;  // the scan came before any frame header
    at += 2 + length;
  }
  return false;
}

// The size a PNG's, TIFF's or JPEG's header declares, checked before the decoder allocates for
// it. A PNG's IHDR comes first; a TIFF's first directory holds ImageWidth (256) and ImageLength
// (257), each SHORT or LONG, and SamplesPerPixel (277); a JPEG's frame header follows its tables.
Status CheckDeclaredSize(const std::filesystem::path& path, const std::vector<uint8_t>& bytes,
                         ImageFormat format) {
  int64_t width = -1, height = -1, samples = 1;
  if (format == ImageFormat::kJpeg && !JpegFrameSize(bytes, width, height, samples))
    return MakeError(ErrorCode::kCorrupt, "'{}': a JPEG without its frame header (truncated?)",
                     path.string());
  if (format == ImageFormat::kPng) {
    if (bytes.size() < 33 || std::memcmp(bytes.data() + 12, "IHDR", 4) != 0)
      return MakeError(ErrorCode::kCorrupt, "'{}': a PNG without its IHDR header", path.string());
    width = BigEndian32(bytes, 16);
    height = BigEndian32(bytes, 20);
    const uint8_t colour = bytes[25];
    samples = colour == 2 ? 3 : colour == 4 ? 2 : colour == 6 ? 4 : 1;
  } else if (format == ImageFormat::kTiff) {
    const bool little = bytes[0] == 'I';
    if (bytes.size() < 8)
      return MakeError(ErrorCode::kCorrupt, "'{}': a TIFF shorter than its header", path.string());
    const uint64_t ifd = Tiff32(bytes, 4, little);
    if (ifd + 2 > bytes.size())
      return MakeError(ErrorCode::kCorrupt, "'{}': the TIFF's first directory is past its end",
                       path.string());
    const uint16_t entries = Tiff16(bytes, size_t(ifd), little);
    for (uint16_t i = 0; i < entries; ++i) {
      const uint64_t at = ifd + 2 + 12 * uint64_t(i);
      if (at + 12 > bytes.size()) break;
      const uint16_t tag = Tiff16(bytes, size_t(at), little),
                     type = Tiff16(bytes, size_t(at + 2), little);
      const int64_t value = type == 3 ? Tiff16(bytes, size_t(at + 8), little)
                                      : int64_t(Tiff32(bytes, size_t(at + 8), little));
      if (tag == 256) width = value;
      if (tag == 257) height = value;
      if (tag == 277) samples = value;
    }
    if (width < 0 || height < 0)
      return MakeError(ErrorCode::kCorrupt, "'{}': the TIFF declares no width or height",
                       path.string());
  }
  if (width > INT32_MAX || height > INT32_MAX)
    return MakeError(ErrorCode::kCorrupt, "'{}' declares {} x {} pixels", path.string(), width,
                     height);
  if (Status fits = CheckImageSize(width, height, std::clamp<int64_t>(samples, 1, kMaxChannels), 2);
      !fits)
    return std::unexpected(fits.error().WithContext(fmt::format("'{}'", path.string())));
  return Ok();
}

// Toile keeps RGB(A) in memory; OpenCV's codecs use BGR(A).
cv::Mat SwapRedBlue(const cv::Mat& mat) {
  cv::Mat out;
  if (mat.channels() == 3)
    cv::cvtColor(mat, out, cv::COLOR_RGB2BGR);
  else if (mat.channels() == 4)
    cv::cvtColor(mat, out, cv::COLOR_RGBA2BGRA);
  else
    out = mat;
  return out;
}

template <PixelType T>
Status WriteEncoded(const std::filesystem::path& path, ConstImageView<T> image,
                    Durability durability) {
  TOILE_ASSIGN_OR_RETURN(ImageFormat format, FormatFromPath(path));
  if (format == ImageFormat::kExr) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'{}': integer pixels cannot be written as OpenEXR; use WriteExr",
                     path.string());
  }
  if (format == ImageFormat::kJpeg) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'{}': Toile reads JPEG but writes only lossless PNG or TIFF", path.string());
  }
  if (image.empty() || image.channels() == 2) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'{}': cannot encode a {}x{} image with {} channels", path.string(),
                     image.width(), image.height(), image.channels());
  }
  std::vector<uint8_t> bytes;
  try {
    std::vector<int> params;
    // PNG at OpenCV's speed setting (no IMWRITE_PNG_COMPRESSION given: zlib level 1, the SUB
    // filter on every row, run-length matching): twice as fast as level 1 with libpng's
    // adaptive filter choice, for noisy camera frames of about the same size.
    if (format == ImageFormat::kPng)
      params = {cv::IMWRITE_PNG_STRATEGY, cv::IMWRITE_PNG_STRATEGY_RLE};
    if (!cv::imencode(format == ImageFormat::kPng ? ".png" : ".tiff", SwapRedBlue(ToMat(image)),
                      bytes, params)) {
      return MakeError(ErrorCode::kIo, "encoding '{}' as {} failed", path.string(),
                       EnumToString(format));
    }
  } catch (const cv::Exception& e) {
    return MakeError(ErrorCode::kIo, "encoding '{}': {}", path.string(), e.what());
  }
  return WriteFileAtomic(path, bytes, durability);
}

class MemoryOStream : public Imf::OStream {
 public:
  MemoryOStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    if (position_ + n > bytes_.size()) bytes_.resize(position_ + n);
    std::memcpy(bytes_.data() + position_, c, static_cast<size_t>(n));
    position_ += static_cast<size_t>(n);
  }
  uint64_t tellp() override { return position_; }
  void seekp(uint64_t pos) override { position_ = pos; }
  std::vector<uint8_t> Take() { return std::move(bytes_); }

 private:
  std::vector<uint8_t> bytes_;
  size_t position_ = 0;
};

class MemoryIStream : public Imf::IStream {
 public:
  MemoryIStream(const std::vector<uint8_t>& bytes, const std::string& name)
      : Imf::IStream(name.c_str()), bytes_(bytes) {}
  bool read(char c[], int n) override {
    // OpenEXR passes counts a lying header implies: negative, or past the end.
    if (n < 0 || position_ > bytes_.size() || static_cast<size_t>(n) > bytes_.size() - position_) {
      throw std::runtime_error("unexpected end of file (truncated?)");
    }
    std::memcpy(c, bytes_.data() + position_, static_cast<size_t>(n));
    position_ += static_cast<size_t>(n);
    return position_ < bytes_.size();
  }
  uint64_t tellg() override { return position_; }
  void seekg(uint64_t pos) override { position_ = pos; }

 private:
  const std::vector<uint8_t>& bytes_;
  size_t position_ = 0;
};

Imf::Compression ToImf(ExrCompression compression) {
  switch (compression) {
    case ExrCompression::kNone:
      return Imf::NO_COMPRESSION;
    case ExrCompression::kZip:
      return Imf::ZIP_COMPRESSION;
    case ExrCompression::kZips:
      return Imf::ZIPS_COMPRESSION;
    case ExrCompression::kPiz:
      return Imf::PIZ_COMPRESSION;
    case ExrCompression::kRle:
      return Imf::RLE_COMPRESSION;
    case ExrCompression::kPxr24:
      return Imf::PXR24_COMPRESSION;
    case ExrCompression::kB44:
      return Imf::B44_COMPRESSION;
  }
  return Imf::ZIP_COMPRESSION;
}

// OpenEXR's own check of a header's sizes, before it allocates its line buffers: no side of
// an image or a tile over 2^20 pixels (OpenEXR refuses the file with a message).
void LimitExrSizes() {
  static const bool once = [] {
    Imf::Header::setMaxImageSize(1 << 20, 1 << 20);
    Imf::Header::setMaxTileSize(1 << 16, 1 << 16);
    return true;
  }();
  (void)once;
}

std::vector<std::string> DefaultChannelNames(int channels) {
  switch (channels) {
    case 1:
      return {"Y"};
    case 2:
      return {"Y", "A"};
    case 3:
      return {"R", "G", "B"};
    default:
      return {"R", "G", "B", "A"};
  }
}

}  // namespace

Result<ImageFormat> FormatFromPath(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext == ".png") return ImageFormat::kPng;
  if (ext == ".tif" || ext == ".tiff") return ImageFormat::kTiff;
  if (ext == ".exr") return ImageFormat::kExr;
  if (ext == ".jpg" || ext == ".jpeg") return ImageFormat::kJpeg;
  return MakeError(
      ErrorCode::kInvalidArgument,
      "'{}': unknown image extension '{}' (expected .png, .tif, .tiff, .exr, .jpg or .jpeg)",
      path.string(), ext);
}

Result<AnyImage> ReadImage(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(ImageFormat format, FormatFromPath(path));
  if (format == ImageFormat::kExr) {
    TOILE_ASSIGN_OR_RETURN(ExrImage exr, ReadExr(path));
    return AnyImage(std::move(exr.pixels));
  }
  TOILE_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(path));
  TOILE_RETURN_IF_ERROR(CheckMagic(path, bytes, format));
  TOILE_RETURN_IF_ERROR(CheckDeclaredSize(path, bytes, format));
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return MakeError(ErrorCode::kCorrupt, "'{}': cannot decode: {}", path.string(), e.what());
  }
  if (decoded.empty()) {
    return MakeError(ErrorCode::kCorrupt, "'{}': {} data cannot be decoded (truncated or damaged)",
                     path.string(), EnumToString(format));
  }
  cv::Mat rgb = SwapRedBlue(decoded);
  switch (rgb.depth()) {
    case CV_8U: {
      TOILE_ASSIGN_OR_RETURN(auto image, CopyFromMat<uint8_t>(rgb));
      return AnyImage(std::move(image));
    }
    case CV_16U: {
      TOILE_ASSIGN_OR_RETURN(auto image, CopyFromMat<uint16_t>(rgb));
      return AnyImage(std::move(image));
    }
    case CV_32F: {
      TOILE_ASSIGN_OR_RETURN(auto image, CopyFromMat<float>(rgb));
      return AnyImage(std::move(image));
    }
    default:
      return MakeError(ErrorCode::kUnsupported,
                       "'{}': pixel depth {} is not supported (8/16-bit or float)", path.string(),
                       rgb.depth());
  }
}

Status WriteImage(const std::filesystem::path& path, ConstImageView<uint8_t> image,
                  Durability durability) {
  return WriteEncoded(path, image, durability);
}
Status WriteImage(const std::filesystem::path& path, ConstImageView<uint16_t> image,
                  Durability durability) {
  return WriteEncoded(path, image, durability);
}
Status WriteImage(const std::filesystem::path& path, const AnyImage& image, Durability durability) {
  return std::visit(
      [&](const auto& im) -> Status {
        using T = typename std::decay_t<decltype(im)>::value_type;
        if constexpr (std::same_as<T, float>) {
          ExrWriteOptions options;
          options.durability = durability;
          return WriteExr(path, im.view(), {}, options);
        } else {
          return WriteEncoded<T>(path, im.view(), durability);
        }
      },
      image);
}

Result<std::vector<uint8_t>> EncodeExrPlanes(const std::vector<ExrPlane>& planes,
                                             const ExrWriteOptions& options) {
  if (planes.empty())
    return MakeError(ErrorCode::kInvalidArgument, "an OpenEXR file needs at least one channel");
  const int width = planes[0].image.width(), height = planes[0].image.height();
  if (width == 0 || height == 0)
    return MakeError(ErrorCode::kInvalidArgument, "cannot write an empty image as OpenEXR");
  for (const auto& plane : planes) {
    if (plane.image.width() != width || plane.image.height() != height) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "channel '{}' is {}x{}; the first channel is {}x{}", plane.name,
                       plane.image.width(), plane.image.height(), width, height);
    }
    if (plane.channel < 0 || plane.channel >= plane.image.channels() || plane.name.empty()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "channel '{}' names channel {} of a {}-channel image", plane.name,
                       plane.channel, plane.image.channels());
    }
  }
  try {
    Imf::Header header(width, height);
    header.compression() = ToImf(options.compression);
    for (const auto& [key, value] : options.attributes)
      header.insert(key, Imf::StringAttribute(value));
    const bool half = options.pixel == ExrPixel::kHalf;
    Imf::FrameBuffer frame_buffer;
    // OpenEXR writes half only from half slices, and reads slices of its own layout best:
    // every plane is packed into its own buffer first.
    std::vector<std::vector<Imath::half>> halves(planes.size());
    std::vector<std::vector<float>> floats(planes.size());
    for (size_t p = 0; p < planes.size(); ++p) {
      const ExrPlane& plane = planes[p];
      header.channels().insert(plane.name, Imf::Channel(half ? Imf::HALF : Imf::FLOAT));
      const size_t n = size_t(width) * height;
      if (half)
        halves[p].resize(n);
      else
        floats[p].resize(n);
      for (int y = 0; y < height; ++y) {
        const float* row = plane.image.row(y);
        for (int x = 0; x < width; ++x) {
          const float v = row[x * plane.image.channels() + plane.channel];
          if (half)
            halves[p][size_t(y) * width + x] = Imath::half(v);
          else
            floats[p][size_t(y) * width + x] = v;
        }
      }
      char* base = half ? reinterpret_cast<char*>(halves[p].data())
                        : reinterpret_cast<char*>(floats[p].data());
      const size_t element = half ? sizeof(Imath::half) : sizeof(float);
      frame_buffer.insert(
          plane.name, Imf::Slice(half ? Imf::HALF : Imf::FLOAT, base, element, element * width));
    }
    MemoryOStream stream;
    {
      Imf::OutputFile file(stream, header);
      file.setFrameBuffer(frame_buffer);
      file.writePixels(height);
    }
    return stream.Take();
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kIo, "encoding OpenEXR: {}", e.what());
  }
}

Result<std::vector<uint8_t>> EncodeExr(ConstImageView<float> image,
                                       const std::vector<std::string>& channel_names,
                                       const ExrWriteOptions& options) {
  std::vector<std::string> names =
      channel_names.empty() ? DefaultChannelNames(image.channels()) : channel_names;
  if (static_cast<int>(names.size()) != image.channels()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{} channel names given for an image of {} channels", names.size(),
                     image.channels());
  }
  std::vector<ExrPlane> planes;
  planes.reserve(image.channels());
  for (int c = 0; c < image.channels(); ++c) planes.push_back({names[c], image, c});
  return EncodeExrPlanes(planes, options);
}

Status WriteExrPlanes(const std::filesystem::path& path, const std::vector<ExrPlane>& planes,
                      const ExrWriteOptions& options) {
  auto bytes = EncodeExrPlanes(planes, options);
  if (!bytes)
    return std::unexpected(bytes.error().WithContext(fmt::format("writing '{}'", path.string())));
  return WriteFileAtomic(path, *bytes, options.durability);
}

Status WriteExr(const std::filesystem::path& path, ConstImageView<float> image,
                const std::vector<std::string>& channel_names, const ExrWriteOptions& options) {
  auto bytes = EncodeExr(image, channel_names, options);
  if (!bytes)
    return std::unexpected(bytes.error().WithContext(fmt::format("writing '{}'", path.string())));
  return WriteFileAtomic(path, *bytes, options.durability);
}

Result<ExrImage> ReadExr(const std::filesystem::path& path,
                         const std::vector<std::string>& channels) {
  TOILE_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(path));
  return DecodeExr(bytes, path, channels);
}

Result<ExrImage> DecodeExr(const std::vector<uint8_t>& bytes, const std::filesystem::path& path,
                           const std::vector<std::string>& channels) {
  TOILE_RETURN_IF_ERROR(CheckMagic(path, bytes, ImageFormat::kExr));
  try {
    MemoryIStream stream(bytes, path.string());
    LimitExrSizes();
    Imf::InputFile file(stream);
    const Imf::Header& header = file.header();
    const Imath::Box2i window = header.dataWindow();
    // The data window as 64-bit numbers: a lying header cannot overflow them, and the size is
    // checked before anything is allocated for it.
    const int64_t width = int64_t(window.max.x) - window.min.x + 1;
    const int64_t height = int64_t(window.max.y) - window.min.y + 1;
    if (width <= 0 || height <= 0 || width > INT32_MAX || height > INT32_MAX)
      return MakeError(ErrorCode::kCorrupt, "'{}': a data window of {} x {} pixels", path.string(),
                       width, height);
    std::vector<std::string> names = channels;
    if (names.empty()) {
      for (auto it = header.channels().begin(); it != header.channels().end(); ++it)
        names.emplace_back(it.name());
      // Present colour channels in R, G, B, A order rather than OpenEXR's alphabetical one.
      static const std::vector<std::string> kRgba = {"R", "G", "B", "A"};
      if (std::all_of(names.begin(), names.end(), [](const std::string& n) {
            return std::find(kRgba.begin(), kRgba.end(), n) != kRgba.end();
          })) {
        std::sort(names.begin(), names.end(), [](const std::string& a, const std::string& b) {
          return std::find(kRgba.begin(), kRgba.end(), a) <
                 std::find(kRgba.begin(), kRgba.end(), b);
        });
      }
    }
    if (names.empty() || names.size() > static_cast<size_t>(kMaxChannels)) {
      return MakeError(ErrorCode::kUnsupported,
                       "'{}' has {} channels; 1 to {} can be read into one image", path.string(),
                       names.size(), kMaxChannels);
    }
    for (const auto& name : names) {
      if (!header.channels().findChannel(name)) {
        return MakeError(ErrorCode::kNotFound, "'{}' has no channel '{}'", path.string(), name);
      }
    }
    ExrImage result;
    auto pixels = Image<float>::Allocate(int(width), int(height), static_cast<int>(names.size()));
    if (!pixels)
      return std::unexpected(pixels.error().WithContext(fmt::format("'{}'", path.string())));
    result.pixels = std::move(*pixels);
    result.channel_names = names;
    Imf::FrameBuffer frame_buffer;
    const size_t xstride = sizeof(float) * names.size();
    const size_t ystride = xstride * width;
    // Slice::Make offsets the buffer by the data window's origin in integer arithmetic: the
    // pointer a window far from (0, 0) implies lies outside the buffer, and computing it as a
    // pointer is undefined behaviour (found by fuzzing).
    for (size_t c = 0; c < names.size(); ++c) {
      frame_buffer.insert(names[c], Imf::Slice::Make(Imf::FLOAT, result.pixels.data() + c, window,
                                                     xstride, ystride));
    }
    file.setFrameBuffer(frame_buffer);
    file.readPixels(window.min.y, window.max.y);
    for (auto it = header.begin(); it != header.end(); ++it) {
      if (const auto* text = dynamic_cast<const Imf::StringAttribute*>(&it.attribute())) {
        result.attributes[it.name()] = text->value();
      }
    }
    return result;
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kCorrupt, "'{}': cannot read OpenEXR: {}", path.string(), e.what());
  }
}

}  // namespace toile
