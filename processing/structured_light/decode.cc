#include "toile/processing/structured_light/decode.h"

#include <tbb/parallel_for.h>

#include <cmath>
#include <numbers>

#include "toile/core/validate.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

struct AxisPlan {
  bool coded = false;
  int size = 0;              // projector pixels along the axis
  int bits = 0;
  int coarse_bits = 0;       // bits above the phase period: these must decode without doubt
  std::vector<int> gray, inverse, phase;
};

AxisPlan Plan(const PatternDescriptor& d, PatternAxis axis) {
  AxisPlan plan;
  plan.bits = axis == PatternAxis::kColumns ? d.column_bits : d.row_bits;
  plan.size = axis == PatternAxis::kColumns ? d.options.width : d.options.height;
  plan.coded = plan.bits > 0;
  const int period_bits = std::bit_width(unsigned(d.options.phase_period_px)) - 1;
  plan.coarse_bits = d.options.phase_steps > 0 ? std::max(0, plan.bits - period_bits) : plan.bits;
  for (int b = 0; b < plan.bits; ++b) {
    plan.gray.push_back(d.Find(PatternKind::kGray, axis, b));
    plan.inverse.push_back(d.Find(PatternKind::kGrayInverse, axis, b));
  }
  for (int s = 0; s < d.options.phase_steps; ++s) plan.phase.push_back(d.Find(PatternKind::kPhase, axis, -1, s));
  return plan;
}

struct AxisResult {
  float coordinate = kNaN;
  float gray = -1;
  float modulation = 0;
  uint8_t flags = 0;
};

// Decodes one axis at one pixel from its pattern values `v` (indexed by pattern).
AxisResult DecodeAxis(const AxisPlan& plan, const float* v, float contrast, const PatternOptions& po,
                      const DecodeOptions& o) {
  AxisResult r;
  uint32_t gray = 0;
  int ambiguous_coarse = 0;
  bool all_ok = true;
  const float margin = float(o.min_bit_margin) * contrast;
  for (int b = 0; b < plan.bits; ++b) {
    const float p = v[plan.gray[b]], q = v[plan.inverse[b]];
    gray = (gray << 1) | (p > q ? 1u : 0u);
    if (std::abs(p - q) < margin) {
      all_ok = false;
      if (b < plan.coarse_bits) ++ambiguous_coarse;
    }
  }
  const int whole = int(FromGray(gray));
  if (all_ok && whole < plan.size) r.gray = float(whole);
  // A pixel on a stripe edge sees one bit half on: in a Gray code neighbours differ in that bit
  // alone, so either reading is within a pixel of the truth and the phase settles it. Two or
  // more doubtful bits cannot be an edge: the pixel is refused.
  if (ambiguous_coarse > 1) r.flags |= kDecodeAmbiguousBit;
  if (plan.phase.empty()) {
    r.coordinate = all_ok ? float(whole) : kNaN;
    if (!all_ok) r.flags |= kDecodeAmbiguousBit;
    r.modulation = contrast / 2;
    return r;
  }
  const int n = int(plan.phase.size());
  double s = 0, c = 0;
  for (int k = 0; k < n; ++k) {
    const double theta = 2 * std::numbers::pi * k / n;
    s += v[plan.phase[k]] * std::sin(theta);
    c += v[plan.phase[k]] * std::cos(theta);
  }
  r.modulation = float(2.0 / n * std::sqrt(s * s + c * c));
  if (r.modulation < float(o.min_modulation) * contrast / 2) r.flags |= kDecodeLowModulation;
  double phi = std::atan2(s, c);
  if (phi < 0) phi += 2 * std::numbers::pi;
  const double period = po.phase_period_px;
  const double local = phi / (2 * std::numbers::pi) * period - 0.5;
  // The period from the Gray code; a Gray value off by one at a period edge lands the phase a
  // whole period away, which the comparison below puts right.
  double coordinate = std::floor(double(whole) / period) * period + local;
  if (coordinate - whole > period / 2) coordinate -= period;
  if (coordinate - whole < -period / 2) coordinate += period;
  if (std::abs(coordinate - whole) > o.max_phase_gray_disagreement_px) r.flags |= kDecodePhaseMismatch;
  if (coordinate < -0.5 || coordinate > plan.size - 0.5) r.flags |= kDecodeOutOfRange;
  r.coordinate = float(coordinate);
  return r;
}

template <typename T>
void LumaRow(const AnyImage& frame, int y, float* out) {
  const auto& image = std::get<Image<T>>(frame);
  const T* row = image.view().row(y);
  const int c = image.channels();
  const float scale = 1.0f / c;
  for (int x = 0; x < image.width(); ++x) {
    float sum = 0;
    for (int k = 0; k < c; ++k) sum += row[x * c + k];
    out[x] = sum * scale;
  }
}

template <typename T>
void MaxRow(const AnyImage& frame, int y, float* out) {
  const auto& image = std::get<Image<T>>(frame);
  const T* row = image.view().row(y);
  const int c = image.channels();
  for (int x = 0; x < image.width(); ++x) {
    T m = 0;
    for (int k = 0; k < c; ++k) m = std::max(m, row[x * c + k]);
    out[x] = std::max(out[x], float(m));
  }
}

}  // namespace

Status DecodeOptions::Validate() const {
  return Check()
      .NonNegative("min_contrast_dn", min_contrast_dn)
      .InRange("min_bit_margin", min_bit_margin, 0.0, 1.0)
      .InRange("min_modulation", min_modulation, 0.0, 1.0)
      .Positive("max_phase_gray_disagreement_px", max_phase_gray_disagreement_px)
      .InOpenRange("saturation_fraction", saturation_fraction, 0.0, 1.0 + 1e-9)
      .Done();
}

ProjectorCoordinates ProjectorCoordinates::Empty(int width, int height) {
  ProjectorCoordinates out;
  out.column = Image<float>(width, height, 1, kNaN);
  out.row = Image<float>(width, height, 1, kNaN);
  out.gray_column = Image<float>(width, height, 1, -1.f);
  out.gray_row = Image<float>(width, height, 1, -1.f);
  out.modulation = Image<float>(width, height, 1, 0.f);
  out.flags = Image<uint8_t>(width, height, 1, 0);
  return out;
}

double ProjectorCoordinates::ValidFraction(ConstImageView<uint8_t> mask) const {
  size_t valid_count = 0, total = 0;
  for (int y = 0; y < height(); ++y) {
    for (int x = 0; x < width(); ++x) {
      if (!mask.empty() && mask(x, y) == 0) continue;
      ++total;
      valid_count += valid(x, y);
    }
  }
  return total ? double(valid_count) / total : 0.0;
}

Result<ProjectorCoordinates> DecodeExposure(const PatternDescriptor& d, std::span<const AnyImage* const> frames,
                                            int bit_depth, const DecodeOptions& o) {
  TOILE_RETURN_IF_ERROR(o.Validate());
  if (static_cast<int>(frames.size()) != d.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "the pattern descriptor lists {} patterns but {} frames were given",
                     d.size(), frames.size());
  }
  if (bit_depth < 1 || bit_depth > 16) return MakeError(ErrorCode::kInvalidArgument, "bit depth {} is not 1 to 16", bit_depth);
  const AnyImage& first = *frames[0];
  const int w = WidthOf(first), h = HeightOf(first);
  for (size_t i = 0; i < frames.size(); ++i) {
    const AnyImage& f = *frames[i];
    if (WidthOf(f) != w || HeightOf(f) != h || DepthOf(f) != DepthOf(first) || ChannelsOf(f) != ChannelsOf(first)) {
      return MakeError(ErrorCode::kInvalidArgument, "frame {} is {}x{} {} with {} channels; frame 0 is {}x{} {} with {}", i,
                       WidthOf(f), HeightOf(f), ToString(DepthOf(f)), ChannelsOf(f), w, h, ToString(DepthOf(first)),
                       ChannelsOf(first));
    }
  }
  if (DepthOf(first) == PixelDepth::kF32) {
    return MakeError(ErrorCode::kUnsupported, "structured-light frames must be 8- or 16-bit, not float");
  }
  const bool u8 = DepthOf(first) == PixelDepth::kU8;
  const int white = d.Find(PatternKind::kWhite), black = d.Find(PatternKind::kBlack);
  const AxisPlan columns = Plan(d, PatternAxis::kColumns), rows = Plan(d, PatternAxis::kRows);
  const float saturation = float(o.saturation_fraction * ((1 << bit_depth) - 1));
  const int n = d.size();

  ProjectorCoordinates out = ProjectorCoordinates::Empty(w, h);
  tbb::parallel_for(0, h, [&](int y) {
    std::vector<float> values(size_t(n) * w), peak(w, 0.f), pixel(n);
    for (int i = 0; i < n; ++i) {
      if (u8) {
        LumaRow<uint8_t>(*frames[i], y, values.data() + size_t(i) * w);
        MaxRow<uint8_t>(*frames[i], y, peak.data());
      } else {
        LumaRow<uint16_t>(*frames[i], y, values.data() + size_t(i) * w);
        MaxRow<uint16_t>(*frames[i], y, peak.data());
      }
    }
    for (int x = 0; x < w; ++x) {
      for (int i = 0; i < n; ++i) pixel[i] = values[size_t(i) * w + x];
      uint8_t flags = 0;
      if (peak[x] >= saturation) flags |= kDecodeSaturated;
      const float contrast = pixel[white] - pixel[black];
      if (!(contrast >= float(o.min_contrast_dn)) || contrast <= 0) {
        out.flags(x, y) = flags | kDecodeLowContrast;
        continue;
      }
      float modulation = std::numeric_limits<float>::infinity();
      if (columns.coded) {
        const AxisResult r = DecodeAxis(columns, pixel.data(), contrast, d.options, o);
        out.column(x, y) = r.coordinate;
        out.gray_column(x, y) = r.gray;
        modulation = std::min(modulation, r.modulation);
        flags |= r.flags;
      }
      if (rows.coded) {
        const AxisResult r = DecodeAxis(rows, pixel.data(), contrast, d.options, o);
        out.row(x, y) = r.coordinate;
        out.gray_row(x, y) = r.gray;
        modulation = std::min(modulation, r.modulation);
        flags |= r.flags;
      }
      out.modulation(x, y) = modulation;
      out.flags(x, y) = flags;
    }
  });
  return out;
}

Result<ProjectorCoordinates> MergeExposures(std::span<const ProjectorCoordinates> exposures) {
  if (exposures.empty()) return MakeError(ErrorCode::kInvalidArgument, "no exposure to merge");
  const int w = exposures[0].width(), h = exposures[0].height();
  for (size_t e = 1; e < exposures.size(); ++e) {
    if (exposures[e].width() != w || exposures[e].height() != h) {
      return MakeError(ErrorCode::kInvalidArgument, "exposure {} is {}x{}, exposure 0 {}x{}", e, exposures[e].width(),
                       exposures[e].height(), w, h);
    }
  }
  ProjectorCoordinates out = ProjectorCoordinates::Empty(w, h);
  out.exposure = Image<uint8_t>(w, h, 1, 0);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      int best = -1, best_any = 0;
      for (int e = 0; e < int(exposures.size()); ++e) {
        const auto& ex = exposures[e];
        if (ex.modulation(x, y) > exposures[best_any].modulation(x, y)) best_any = e;
        if (ex.valid(x, y) && (best < 0 || ex.modulation(x, y) > exposures[best].modulation(x, y))) best = e;
      }
      const int chosen = best >= 0 ? best : best_any;
      const auto& ex = exposures[chosen];
      out.column(x, y) = ex.column(x, y);
      out.row(x, y) = ex.row(x, y);
      out.gray_column(x, y) = ex.gray_column(x, y);
      out.gray_row(x, y) = ex.gray_row(x, y);
      out.modulation(x, y) = ex.modulation(x, y);
      out.flags(x, y) = ex.flags(x, y);
      out.exposure(x, y) = uint8_t(ex.exposure_index);
    }
  });
  return out;
}

}  // namespace toile::processing
