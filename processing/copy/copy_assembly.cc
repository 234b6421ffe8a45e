// The digital copy assembled from a heightfield and a reflectance fit: the textures resampled
// to half floats, the holes filled from their nearest texel, the relief boxes and the manifest.
#include <Imath/half.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <nlohmann/json.hpp>

#include "toile/core/files.h"
#include "toile/core/heightfield.h"
#include "toile/core/validate.h"
#include "toile/processing/copy/digital_copy.h"

namespace toile::processing {
namespace {

// The nearest half, saturated at the largest finite one (65504): a fit's extreme rho_s must not
// become infinite.
float ToHalf(float v) {
  constexpr float kHalfMax = 65504.f;
  return float(Imath::half(std::clamp(v, -kHalfMax, kHalfMax)));
}

// Fills the texels where `known` is 0 with the value of the nearest known texel (breadth first,
// 4-connected). False when nothing is known.
bool FillFromNearest(Image<float>& image, Image<uint8_t> known) {
  std::deque<std::pair<int, int>> queue;
  for (int j = 0; j < image.height(); ++j)
    for (int i = 0; i < image.width(); ++i)
      if (known(i, j)) queue.emplace_back(i, j);
  if (queue.empty()) return false;
  constexpr int kDi[4] = {1, -1, 0, 0}, kDj[4] = {0, 0, 1, -1};
  while (!queue.empty()) {
    const auto [i, j] = queue.front();
    queue.pop_front();
    for (int d = 0; d < 4; ++d) {
      const int ni = i + kDi[d], nj = j + kDj[d];
      if (ni < 0 || nj < 0 || ni >= image.width() || nj >= image.height() || known(ni, nj))
        continue;
      known(ni, nj) = 255;
      for (int c = 0; c < image.channels(); ++c) image(ni, nj, c) = image(i, j, c);
      queue.emplace_back(ni, nj);
    }
  }
  return true;
}

Image<uint8_t> KnownMask(ConstImageView<uint8_t> mask, int w, int h) {
  if (mask.empty()) return Image<uint8_t>(w, h, 1, uint8_t(255));
  Image<uint8_t> known = Image<uint8_t>::CopyOf(mask);
  return known;
}

}  // namespace

Status BlendDefaults::Validate() const {
  return Check()
      .Positive("k", k)
      .NonNegative("eps_min", eps_min)
      .That(eps_max > eps_min, "eps_max",
            fmt::format("= {}: must be > eps_min ({})", eps_max, eps_min))
      .Done();
}

Heightfield CopyHeightfield(const DigitalCopy& copy) {
  const int w = copy.manifest.width, h = copy.manifest.height;
  Heightfield hf;
  hf.pitch_mm = copy.manifest.pitch_mm;
  hf.height = Image<float>(w, h, 1);
  hf.valid = Image<uint8_t>(w, h, 1, uint8_t(255));
  hf.normal = Image<float>(w, h, 3);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float nx = copy.geometry(i, j, 1), ny = copy.geometry(i, j, 2);
      hf.height(i, j) = copy.geometry(i, j, 0);
      hf.normal(i, j, 0) = nx;
      hf.normal(i, j, 1) = ny;
      hf.normal(i, j, 2) = std::sqrt(std::max(0.f, 1 - nx * nx - ny * ny));
    }
  hf.max_height_mm = *std::max_element(hf.height.values().begin(), hf.height.values().end());
  return hf;
}

namespace {

// The sources agree with the heights in size, and their options are valid.
Status CheckSources(const CopySources& s) {
  const int w = s.height.width(), h = s.height.height();
  TOILE_RETURN_IF_ERROR(Check()
                            .Positive("pitch_mm", s.pitch_mm)
                            .AtLeast("width", w, 2)
                            .AtLeast("height", h, 2)
                            .Nested("relief", s.relief.Validate())
                            .Nested("blend", s.blend.Validate())
                            .Done());
  auto same_size = [&](std::string_view name, int width, int height, int channels,
                       int expected) -> Status {
    if (width != w || height != h || channels != expected)
      return MakeError(ErrorCode::kInvalidArgument,
                       "{}: {} x {} x {} where the heights are {} x {} x {}", name, width, height,
                       channels, w, h, expected);
    return Ok();
  };
  TOILE_RETURN_IF_ERROR(
      same_size("normal", s.normal.width(), s.normal.height(), s.normal.channels(), 3));
  TOILE_RETURN_IF_ERROR(
      same_size("rho_d", s.rho_d.width(), s.rho_d.height(), s.rho_d.channels(), 3));
  TOILE_RETURN_IF_ERROR(
      same_size("rho_s", s.rho_s.width(), s.rho_s.height(), s.rho_s.channels(), 3));
  TOILE_RETURN_IF_ERROR(same_size("lobe", s.lobe.width(), s.lobe.height(), s.lobe.channels(), 4));
  if (!s.valid.empty())
    TOILE_RETURN_IF_ERROR(same_size("valid", s.valid.width(), s.valid.height(), 1, 1));
  if (!s.fitted.empty())
    TOILE_RETURN_IF_ERROR(same_size("fitted", s.fitted.width(), s.fitted.height(), 1, 1));
  return Ok();
}

// The geometry texture (h, nx, ny) in half floats: the holes' heights from their nearest texel,
// their normals from those heights.
Result<Image<float>> GeometryTexture(const CopySources& s) {
  const int w = s.height.width(), h = s.height.height();
  Image<uint8_t> valid = KnownMask(s.valid, w, h);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (!std::isfinite(s.height(i, j))) valid(i, j) = 0;
  Image<float> heights(w, h, 1, 0.f), normal(w, h, 3, 0.f);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (valid(i, j)) {
        heights(i, j) = s.height(i, j);
        for (int c = 0; c < 3; ++c) normal(i, j, c) = s.normal(i, j, c);
      }
  if (!FillFromNearest(heights, valid.Clone()))
    return MakeError(ErrorCode::kInvalidArgument,
                     "the heightfield has no valid texel: nothing to copy");
  // The holes' normals come from their filled heights.
  const Image<float> filled_normals = NormalsFromHeights(heights.view(), s.pitch_mm);
  Image<float> geometry(w, h, 3);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const float* n = valid(i, j) ? normal.view().pixel(i, j) : filled_normals.view().pixel(i, j);
      const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      geometry(i, j, 0) = ToHalf(heights(i, j));
      geometry(i, j, 1) = len > 0 ? ToHalf(n[0] / len) : 0.f;
      geometry(i, j, 2) = len > 0 ? ToHalf(n[1] / len) : 0.f;
      // Rounding may lengthen (nx, ny) past 1 at grazing normals.
      const float nx = geometry(i, j, 1), ny = geometry(i, j, 2), r2 = nx * nx + ny * ny;
      if (r2 > 1) {
        geometry(i, j, 1) = ToHalf(nx / std::sqrt(r2) * 0.9995f);
        geometry(i, j, 2) = ToHalf(ny / std::sqrt(r2) * 0.9995f);
      }
    }
  return geometry;
}

// A reflectance texture in half floats, the unfitted texels from their nearest fitted one; a
// lobe's exponent k clamped to [1, 500], other values to at least 0.
Result<Image<float>> ReflectanceTexture(ConstImageView<float> source, int channels, bool lobe,
                                        const Image<uint8_t>& fitted) {
  const int w = fitted.width(), h = fitted.height();
  Image<float> image(w, h, channels, 0.f);
  Image<uint8_t> known = fitted.Clone();
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      bool finite = true;
      for (int c = 0; c < channels; ++c) finite = finite && std::isfinite(source(i, j, c));
      if (!finite) known(i, j) = 0;
      if (!known(i, j)) continue;
      for (int c = 0; c < channels; ++c) {
        float v = source(i, j, c);
        if (lobe && c == 3) v = std::clamp(v, 1.f, 500.f);
        if (!lobe) v = std::max(v, 0.f);
        image(i, j, c) = v;
      }
    }
  if (!FillFromNearest(image, std::move(known)))
    return MakeError(ErrorCode::kInvalidArgument,
                     "no texel has a fitted reflectance: nothing to copy");
  for (float& v : image.values()) v = ToHalf(v);
  return image;
}

// The manifest, with the relief's boxes and the bump plane between the lowest and highest heights.
Status AddManifestAndBoxes(const CopySources& s, DigitalCopy& copy) {
  CopyManifest& m = copy.manifest;
  m.width = copy.geometry.width();
  m.height = copy.geometry.height();
  m.pitch_mm = s.pitch_mm;
  m.delta0 = s.relief.delta0;
  m.cell_texels = s.relief.cell_texels;
  m.blend = s.blend;
  m.provenance = s.provenance;
  const Heightfield hf = CopyHeightfield(copy);
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float v : hf.height.values()) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  m.min_height_mm = lo;
  m.max_height_mm = hi;
  TOILE_ASSIGN_OR_RETURN(Relief relief, ClassifyRelief(hf, s.relief));
  m.bump_plane_mm = std::clamp(relief.bump_plane_mm, lo, hi);
  copy.boxes = std::move(relief.boxes);
  return Ok();
}

}  // namespace

Result<DigitalCopy> AssembleCopy(const CopySources& s) {
  TOILE_RETURN_IF_ERROR(CheckSources(s));
  DigitalCopy copy;
  TOILE_ASSIGN_OR_RETURN(copy.geometry, GeometryTexture(s));
  const Image<uint8_t> fitted = KnownMask(s.fitted, s.height.width(), s.height.height());
  TOILE_ASSIGN_OR_RETURN(copy.rho_d, ReflectanceTexture(s.rho_d, 3, false, fitted));
  TOILE_ASSIGN_OR_RETURN(copy.rho_s, ReflectanceTexture(s.rho_s, 3, false, fitted));
  TOILE_ASSIGN_OR_RETURN(copy.lobe, ReflectanceTexture(s.lobe, 4, true, fitted));
  TOILE_RETURN_IF_ERROR(AddManifestAndBoxes(s, copy));
  TOILE_RETURN_IF_ERROR(ValidateCopy(copy, "assembled copy"));
  return copy;
}

}  // namespace toile::processing
