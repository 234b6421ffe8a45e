// How large each texture of a copy would be under each lossless compression (the survey that
// docs/digital-copy.md reports and WriteCopy's kAuto relies on).
#include "copy_files.h"

namespace toile::processing {

using namespace copy_files;

Result<std::vector<CompressionMeasurement>> MeasureCopyCompressions(const DigitalCopy& copy) {
  std::vector<CompressionMeasurement> out;
  for (const TextureSpec& spec : Textures()) {
    CompressionMeasurement m{spec.name, {}};
    for (ExrCompression c : kLossless) {
      TOILE_ASSIGN_OR_RETURN(
          auto bytes, EncodeExrPlanes(Planes(copy.*spec.image, spec.channels), TextureOptions(c)));
      m.bytes.emplace_back(c, bytes.size());
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace toile::processing
