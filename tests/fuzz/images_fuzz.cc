// The PNG, TIFF, JPEG and OpenEXR readers: an image either fails with an error or has consistent
// dimensions, whatever its header claims.
#include <cstring>

#include "fuzz.h"
#include "toile/core/image_io.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;

namespace {

void CheckImage(const toile::AnyImage& image) {
  std::visit(
      [](const auto& im) {
        Require(im.width() > 0 && im.height() > 0, "a decoded image has pixels");
        Require(im.channels() >= 1 && im.channels() <= toile::kMaxChannels, "1 to 4 channels");
        Require(toile::CheckImageSize(im.width(), im.height(), im.channels(),
                                      sizeof(typename std::decay_t<decltype(im)>::value_type))
                    .has_value(),
                "within the allocation limit");
        Require(im.data() != nullptr, "pixels allocated");
        // Touch the last sample: the buffer is as large as the dimensions say.
        volatile auto last = im.data()[size_t(im.width()) * im.height() * im.channels() - 1];
        (void)last;
      },
      image);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // The extension follows the signature, so each reader sees what it would be given.
  const char* extension = ".png";
  if (size >= 4 && (std::memcmp(data, "II*\0", 4) == 0 || std::memcmp(data, "MM\0*", 4) == 0))
    extension = ".tiff";
  if (size >= 4 && std::memcmp(data, "\x76\x2f\x31\x01", 4) == 0) extension = ".exr";
  if (size >= 3 && std::memcmp(data, "\xff\xd8\xff", 3) == 0) extension = ".jpg";
  const fs::path path = toile::fuzz::Scratch() / (std::string("image") + extension);
  toile::fuzz::WriteFile(path, data, size);
  if (auto image = toile::ReadImage(path)) CheckImage(*image);
  if (std::string_view(extension) == ".exr") {
    const std::vector<uint8_t> bytes(data, data + size);
    if (auto exr = toile::DecodeExr(bytes, path)) {
      CheckImage(toile::AnyImage(std::move(exr->pixels)));
      Require(int(exr->channel_names.size()) >= 1, "an EXR has named channels");
    }
  }
  return 0;
}
