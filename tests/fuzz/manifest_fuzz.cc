// The digital copy's manifest, read with the copy's own textures beside it: a copy either fails
// to read with an error, or passes its own validation with textures of the manifest's size. No
// number in a manifest (a size, a version, a CRC, a box) is undefined behaviour.
#include <cstdlib>

#include "fuzz.h"
#include "toile/processing/copy/digital_copy.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;
using namespace toile;

namespace {

// An 8 x 6 copy of a flat painting, written once: the textures a fuzzed manifest refers to.
const fs::path& CopyDirectory() {
  static const fs::path dir = [] {
    fs::path d = fuzz::Scratch() / "copy";
    processing::DigitalCopy copy;
    copy.manifest.width = 8;
    copy.manifest.height = 6;
    copy.manifest.pitch_mm = 0.1;
    copy.manifest.delta0 = 0.5;
    copy.manifest.cell_texels = 4;
    copy.manifest.max_height_mm = 0.1f;
    copy.manifest.bump_plane_mm = 0.05f;
    copy.geometry = Image<float>(8, 6, 3, 0.f);
    copy.rho_d = Image<float>(8, 6, 3, 0.5f);
    copy.rho_s = Image<float>(8, 6, 3, 0.1f);
    copy.lobe = Image<float>(8, 6, 4, 1.f);
    for (int y = 0; y < 6; ++y)
      for (int x = 0; x < 8; ++x) copy.lobe(x, y, 3) = 10;
    auto written = processing::WriteCopy(d, copy);
    Require(bool(written), written ? "" : written.error().message());
    if (const char* seed = std::getenv("TOILE_FUZZ_SEED")) fs::copy_file(d / "manifest.json", seed);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path& dir = CopyDirectory();
  fuzz::WriteFile(dir / "manifest.json", data, size);
  auto copy = processing::ReadCopy(dir);
  if (!copy) return 0;
  Require(processing::ValidateCopy(*copy).has_value(), "a copy that reads is valid");
  Require(copy->geometry.width() == copy->manifest.width &&
              copy->geometry.height() == copy->manifest.height,
          "textures of the manifest's size");
  return 0;
}
