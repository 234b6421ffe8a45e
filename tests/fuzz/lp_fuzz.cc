// RTI light files (.lp): one read either fails naming the line, or gives one unit direction per
// image.
#include <cmath>

#include "fuzz.h"
#include "toile/processing/reflectance/rti.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path dir = toile::fuzz::Scratch() / "rti";
  fs::create_directories(dir);
  // The images an .lp may name, so that reading goes past the image check.
  for (const char* name : {"a.png", "b.png", "c.png", "img_000.png", "img_001.png"})
    if (!fs::exists(dir / name)) std::ofstream(dir / name) << "x";
  toile::fuzz::WriteFile(dir / "lights.lp", data, size);
  auto lights = toile::processing::ReadLightFile(dir / "lights.lp");
  if (!lights) return 0;
  Require(lights->images.size() == lights->directions.size(), "one direction per image");
  for (const auto& d : lights->directions)
    Require(std::isfinite(d.norm()) && std::abs(d.norm() - 1) < 1e-6, "unit directions");
  return 0;
}
