// Digital copies of simulated paintings' ground truth, for the render tests and benchmarks.
#pragma once

#include <fmt/format.h>

#include <memory>

#include "toile/processing/copy/digital_copy.h"
#include "toile/render/renderer.h"
#include "toile/sim/painting.h"

namespace toile::render::testing {

// The digital copy of a simulated painting's ground truth (what the issue allows to stand in
// for the measured heightfield and reflectance).
inline std::shared_ptr<const DigitalCopy> TruthCopy(
    const sim::PaintingOptions& options,
    processing::ReliefOptions relief = processing::CopyReliefDefaults()) {
  auto painting = sim::GeneratePainting(options);
  if (!painting) {
    fmt::print(stderr, "painting: {}\n", painting.error().message());
    return nullptr;
  }
  const sim::CanvasTruth truth = sim::TrueCanvasMaps(*painting);
  processing::CopySources sources;
  sources.height = truth.height;
  sources.normal = truth.normal;
  sources.rho_d = truth.rho_d;
  sources.rho_s = truth.rho_s;
  sources.lobe = truth.lobe;
  sources.pitch_mm = painting->pitch_mm;
  sources.relief = relief;
  sources.provenance = {{"source", "simulated ground truth"},
                        {"seed", std::to_string(options.seed)}};
  auto copy = processing::AssembleCopy(sources);
  if (!copy) {
    fmt::print(stderr, "copy: {}\n", copy.error().message());
    return nullptr;
  }
  return std::make_shared<const DigitalCopy>(std::move(*copy));
}

// The default painting's copy, made once per process.
inline std::shared_ptr<const DigitalCopy> DefaultCopy() {
  static std::shared_ptr<const DigitalCopy> copy = TruthCopy(sim::PaintingOptions{});
  return copy;
}

// A small painting (30 x 22 mm) for the quick tests.
inline std::shared_ptr<const DigitalCopy> SmallCopy() {
  sim::PaintingOptions o;
  o.width_mm = 30;
  o.height_mm = 22;
  o.brush_strokes = 20;
  o.knife_strokes = 4;
  o.underpainting_regions = 6;
  static std::shared_ptr<const DigitalCopy> copy = TruthCopy(o);
  return copy;
}

}  // namespace toile::render::testing
