#include "toile/processing/structured_light/decode.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <numbers>

#include "toile/core/validate.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

struct AxisPlan {
  bool coded = false;
  int size = 0;  // projector pixels along the axis
  int bits = 0;
  std::vector<int> gray, inverse, phase;
};

AxisPlan Plan(const PatternDescriptor& d, PatternAxis axis) {
  AxisPlan plan;
  plan.bits = axis == PatternAxis::kColumns ? d.column_bits : d.row_bits;
  plan.size = axis == PatternAxis::kColumns ? d.options.width : d.options.height;
  plan.coded = plan.bits > 0;
  for (int b = 0; b < plan.bits; ++b) {
    plan.gray.push_back(d.Find(PatternKind::kGray, axis, b));
    plan.inverse.push_back(d.Find(PatternKind::kGrayInverse, axis, b));
  }
  for (int s = 0; s < d.options.phase_steps; ++s)
    plan.phase.push_back(d.Find(PatternKind::kPhase, axis, -1, s));
  return plan;
}

// The inner loops, as functions whose restrict parameters let the compiler vectorise them.
template <typename T>
void AccumulatePhase(float* __restrict sin_sum, float* __restrict cos_sum, const T* __restrict v,
                     float sk, float ck, int w) {
  for (int x = 0; x < w; ++x) {
    sin_sum[x] += float(v[x]) * sk;
    cos_sum[x] += float(v[x]) * ck;
  }
}

// One Gray bit of a row: the bit itself (pattern brighter than inverse), and whether it is
// doubtful, both gathered most significant bit first.
template <typename T>
void AccumulateBit(uint16_t* __restrict bits, uint16_t* __restrict doubtful, const T* __restrict p,
                   const T* __restrict q, const T* __restrict margin, int w) {
  for (int x = 0; x < w; ++x) {
    const T a = p[x], c = q[x];
    const T magnitude = a > c ? T(a - c) : T(c - a);
    bits[x] = uint16_t((bits[x] << 1) | uint16_t(a > c));
    doubtful[x] = uint16_t((doubtful[x] << 1) | uint16_t(magnitude < margin[x]));
  }
}

// Phase (in turns, [0, 1)) and amplitude of a row from its sine and cosine sums. atan2 by a
// minimax polynomial (error under 1e-5 rad, 3e-5 pixel at a 16-pixel period), branch-free so
// that the loop vectorises.
inline void PhaseRow(float* __restrict turns, float* __restrict amplitude,
                     const float* __restrict s, const float* __restrict c, float scale, int w) {
  constexpr float kPi = std::numbers::pi_v<float>;
  for (int x = 0; x < w; ++x) {
    const float ax = std::abs(c[x]), ay = std::abs(s[x]);
    const float lo = std::min(ax, ay), hi = std::max(ax, ay);
    const float a = lo / (hi + 1e-30f), a2 = a * a;
    float r = ((-0.0464964749f * a2 + 0.15931422f) * a2 - 0.327622764f) * a2 * a + a;
    r = ay > ax ? kPi / 2 - r : r;
    r = c[x] < 0 ? kPi - r : r;
    r = s[x] < 0 ? -r : r;
    const float t = r * (0.5f / kPi);
    turns[x] = t < 0 ? t + 1 : t;
    amplitude[x] = scale * std::sqrt(s[x] * s[x] + c[x] * c[x]);
  }
}

// The rows FinishPhaseRow reads and writes.
struct PhaseRowIo {
  const uint32_t* whole;      // binary column from the Gray code
  const uint16_t* gray_bits;  // the Gray bits as read
  const uint16_t* doubtful;   // which of them were doubtful
  const float* turns;         // phase in turns
  const float* amplitude;
  const float* contrast;
  const uint8_t* skip;
  float* coordinate_out;
  float* gray_out;
  float* modulation_out;
  uint8_t* flags_out;
  uint8_t* pending_flags;  // scratch
};

// Per pixel: the phase unwrapped by the Gray code, with the period-edge correction, and the
// checks; branch-free so that the loop vectorises. The period is a power of two.
inline void FinishPhaseRow(const PhaseRowIo& io, int period, int size, int bits,
                           const DecodeOptions& o, int w) {
  const uint32_t* __restrict whole = io.whole;
  const uint16_t* __restrict gray_bits = io.gray_bits;
  const uint16_t* __restrict doubtful = io.doubtful;
  const float* __restrict turns = io.turns;
  const float* __restrict amplitude = io.amplitude;
  const float* __restrict contrast = io.contrast;
  const uint8_t* __restrict skip = io.skip;
  float* __restrict coordinate_out = io.coordinate_out;
  float* __restrict gray_out = io.gray_out;
  float* __restrict modulation_out = io.modulation_out;
  uint8_t* __restrict flags_out = io.flags_out;
  uint8_t* __restrict pending_flags = io.pending_flags;
  const float p = float(period), half = p / 2, min_modulation = float(o.min_modulation) / 2;
  const float max_disagreement = float(o.max_phase_gray_disagreement_px), top = float(size) - 0.5f;
  const uint32_t period_mask = ~uint32_t(period - 1);
  for (int x = 0; x < w; ++x) {
    const float g = float(whole[x]);
    // The period from the Gray code; a Gray value off by one at a period edge lands the phase a
    // whole period away, which the comparison puts right.
    float value = float(whole[x] & period_mask) + turns[x] * p - 0.5f;
    value = value - g > half ? value - p : value;
    value = value - g < -half ? value + p : value;
    // Every bit against the column the phase gives: a pixel on a stripe edge sees that stripe's
    // bit half on, so the bits that flip at the edges of the column's pixel (both within a pixel
    // of the column) may be doubtful or either way; any other bit must read as the column's code
    // says. A pixel that sees two surfaces at once (a depth edge) fails this: its bits and its
    // phase mix different columns. floor by truncation of a positive number (SSE2 has no vector
    // floor): value >= -0.5 - p.
    constexpr float kOffset = 4096;
    const int32_t c = int32_t(value + 0.5f + kOffset) - int32_t(kOffset);
    auto gray = [](int32_t v) { return uint32_t(v) ^ (uint32_t(v) >> 1); };
    const uint32_t edges = (gray(c - 1) ^ gray(c)) | (gray(c) ^ gray(c + 1));
    const uint32_t all_bits = (1u << bits) - 1;
    const uint32_t wrong = (gray(c) ^ gray_bits[x]) & ~edges & all_bits;
    const uint32_t unsure = doubtful[x] & ~edges & all_bits;
    // Bitwise, not short-circuit, logic: no branch in the loop.
    uint8_t flags = uint8_t(unsure != 0) * kDecodeAmbiguousBit;
    flags |= uint8_t(wrong != 0) * kDecodeBitMismatch;
    flags |= uint8_t(amplitude[x] < min_modulation * contrast[x]) * kDecodeLowModulation;
    flags |= uint8_t(std::abs(value - g) > max_disagreement) * kDecodePhaseMismatch;
    flags |= uint8_t((value < -0.5f) | (value > top)) * kDecodeOutOfRange;
    coordinate_out[x] = value;
    pending_flags[x] = flags;
  }
  // The outputs of the pixels that were decoded: a second loop, as the first vectorises only alone.
  for (int x = 0; x < w; ++x) {
    const bool decoded = skip[x] == 0;
    const float g = float(whole[x]);
    gray_out[x] = (decoded & (doubtful[x] == 0) & (g < float(size))) ? g : -1.f;
    coordinate_out[x] = decoded ? coordinate_out[x] : std::numeric_limits<float>::quiet_NaN();
    modulation_out[x] =
        std::min(modulation_out[x], amplitude[x]);  // a skipped pixel's is 0 already
    flags_out[x] |= decoded ? pending_flags[x] : 0;
  }
}

// A pixel whose white frame saturates: its phase from the phase frames that do not, by least
// squares of v_k = a + c cos(2 pi k / n) + s sin(2 pi k / n), written as the sums that a full set
// of n unclipped frames gives (n/2 c, n/2 s). False where too few frames are left, or where they
// do not determine the sinusoid.
// `basis_of_step[k]`: (1, cos, sin) of step k's angle.
template <typename T>
bool FitClippedPhase(const std::vector<const T*>& rows, const std::vector<int>& phase,
                     const std::vector<Eigen::Vector3d>& basis_of_step, int x, float saturation,
                     int min_unclipped, float& sin_sum, float& cos_sum) {
  const int n = int(phase.size());
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  int used = 0;
  for (int k = 0; k < n; ++k) {
    const double v = double(rows[phase[k]][x]);
    if (v >= double(saturation)) continue;
    const Eigen::Vector3d& basis = basis_of_step[size_t(k)];
    normal += basis * basis.transpose();
    rhs += v * basis;
    ++used;
  }
  if (used < min_unclipped) return false;
  const Eigen::LDLT<Eigen::Matrix3d> solve(normal);
  if (solve.info() != Eigen::Success || !solve.isPositive() ||
      solve.vectorD().minCoeff() < 1e-6 * solve.vectorD().maxCoeff())
    return false;
  const Eigen::Vector3d fit = solve.solve(rhs);
  if (!fit.allFinite()) return false;
  cos_sum = float(fit[1] * n / 2);
  sin_sum = float(fit[2] * n / 2);
  return true;
}

// Per-row scratch of one axis.
template <typename T>
struct AxisRow {
  std::vector<uint32_t> gray;
  std::vector<uint16_t> bits, doubtful;
  std::vector<uint8_t> pending_flags;
  std::vector<float> sin_sum, cos_sum, turns, amplitude;
  void Reset(int w, bool phase) {
    gray.resize(w);
    bits.assign(w, 0);
    doubtful.assign(w, 0);
    if (phase) {
      sin_sum.assign(w, 0.f);
      cos_sum.assign(w, 0.f);
      turns.resize(w);
      amplitude.resize(w);
      pending_flags.resize(w);
    }
  }
};

// Decodes one row of one axis: the Gray bits of every pixel bit-plane by bit-plane (loops over
// contiguous rows, which the compiler vectorises), then the phase sums, then per pixel the
// unwrapping and the checks.
template <typename T>
void DecodeAxisRow(const AxisPlan& plan, const std::vector<const T*>& rows, const float* contrast,
                   const T* margin, const uint8_t* skip, const uint8_t* clipped, float saturation,
                   const PatternOptions& po, const DecodeOptions& o, AxisRow<T>& scratch,
                   float* coordinate_out, float* gray_out, float* modulation_out,
                   uint8_t* flags_out, int w) {
  const bool phase = !plan.phase.empty();
  scratch.Reset(w, phase);
  uint32_t* __restrict gray = scratch.gray.data();
  uint16_t* __restrict doubtful = scratch.doubtful.data();
  // The bits gathered in 16 bits (projectors have at most 2^14 = 16384 pixels a side), so that
  // the loop vectorises.
  uint16_t* __restrict bits = scratch.bits.data();
  for (int b = 0; b < plan.bits; ++b) {
    AccumulateBit<T>(bits, doubtful, rows[plan.gray[b]], rows[plan.inverse[b]], margin, w);
  }
  for (int x = 0; x < w; ++x) gray[x] = bits[x];
  const int n = int(plan.phase.size());
  for (int k = 0; k < n; ++k) {
    AccumulatePhase<T>(scratch.sin_sum.data(), scratch.cos_sum.data(), rows[plan.phase[k]],
                       float(std::sin(2 * std::numbers::pi * k / n)),
                       float(std::cos(2 * std::numbers::pi * k / n)), w);
  }
  // A pixel that saturates keeps its phase where enough of its phase frames do not; a Gray code
  // alone reads it (its bits compare a lit frame with a dark one) only with no phase to check it.
  // One refused for its contrast as well (its black saturates too) is named saturated first.
  const int min_unclipped =
      std::max(3, int(std::ceil(o.min_unclipped_phase_fraction * double(n) - 1e-9)));
  std::vector<Eigen::Vector3d> basis(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double angle = 2 * std::numbers::pi * k / n;
    basis[size_t(k)] = {1, std::cos(angle), std::sin(angle)};
  }
  for (int x = 0; x < w; ++x) {
    if (!clipped[x]) continue;
    if (skip[x] || !phase || o.min_unclipped_phase_fraction >= 1 ||
        !FitClippedPhase<T>(rows, plan.phase, basis, x, saturation, min_unclipped,
                            scratch.sin_sum[x], scratch.cos_sum[x]))
      flags_out[x] |= kDecodeSaturated;
  }
  // Gray to binary for the whole row (straight-line shifts: vectorised).
  for (int x = 0; x < w; ++x) {
    uint32_t v = gray[x];
    v ^= v >> 1;
    v ^= v >> 2;
    v ^= v >> 4;
    v ^= v >> 8;
    v ^= v >> 16;
    gray[x] = v;
  }
  if (!phase) {
    const int size = plan.size;
    for (int x = 0; x < w; ++x) {
      const int whole = int(gray[x]);
      const bool in_range = whole < size;
      const bool sure = !doubtful[x];
      gray_out[x] = sure && in_range && !skip[x] ? float(whole) : -1.f;
      coordinate_out[x] = skip[x] ? kNaN : float(whole);
      modulation_out[x] = std::min(modulation_out[x], contrast[x] / 2);
      flags_out[x] |=
          skip[x] ? 0
                  : uint8_t((sure ? 0 : kDecodeAmbiguousBit) | (in_range ? 0 : kDecodeOutOfRange));
    }
    return;
  }
  PhaseRow(scratch.turns.data(), scratch.amplitude.data(), scratch.sin_sum.data(),
           scratch.cos_sum.data(), 2.0f / n, w);
  FinishPhaseRow(
      {gray, bits, doubtful, scratch.turns.data(), scratch.amplitude.data(), contrast, skip,
       coordinate_out, gray_out, modulation_out, flags_out, scratch.pending_flags.data()},
      po.phase_period_px, plan.size, plan.bits, o, w);
}

template <typename T>
void DecodeRows(const PatternDescriptor& d, std::span<const AnyImage* const> frames, int bit_depth,
                const DecodeOptions& o, ProjectorCoordinates& out) {
  const int w = out.width(), h = out.height(), n = d.size();
  const int white = d.Find(PatternKind::kWhite), black = d.Find(PatternKind::kBlack);
  const AxisPlan columns = Plan(d, PatternAxis::kColumns), rows_plan = Plan(d, PatternAxis::kRows);
  const float saturation = float(o.saturation_fraction * ((1 << bit_depth) - 1));
  const float min_contrast = float(o.min_contrast_fraction * ((1 << bit_depth) - 1));
  std::vector<const Image<T>*> images(n);
  for (int i = 0; i < n; ++i) images[i] = &std::get<Image<T>>(*frames[i]);
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& range) {
    std::vector<const T*> rows(n);
    std::vector<float> contrast(w);
    std::vector<T> margin(w);
    std::vector<uint8_t> skip(w), clipped(w);
    AxisRow<T> scratch;
    for (int y = range.begin(); y < range.end(); ++y) {
      for (int i = 0; i < n; ++i) rows[i] = images[i]->view().row(y);
      uint8_t* flags = out.flags.view().row(y);
      float* modulation = out.modulation.view().row(y);
      for (int x = 0; x < w; ++x) {
        contrast[x] = float(rows[white][x]) - float(rows[black][x]);
        // No pattern lights a point more than the white one does: saturation shows there first.
        clipped[x] = float(rows[white][x]) >= saturation;
        uint8_t f = 0;
        const bool low = !(contrast[x] >= min_contrast) || contrast[x] <= 0;
        if (low) f |= kDecodeLowContrast;
        skip[x] = low;
        flags[x] = f;
        modulation[x] = low ? 0.f : std::numeric_limits<float>::infinity();
      }
      // The bit margin, in the frames' own integers (|p - q| < margin <=> |p - q| < ceil(margin)),
      // ceil by truncation (SSE2 has no vector floor; the margin is not negative).
      const float max_margin = float(std::numeric_limits<T>::max()),
                  fraction = float(o.min_bit_margin);
      for (int x = 0; x < w; ++x) {
        const float m = std::min(max_margin, fraction * std::max(contrast[x], 0.f));
        const int32_t whole = int32_t(m);
        margin[x] = T(whole + (float(whole) < m ? 1 : 0));
      }
      // An axis that is not coded stays undecoded (the coded ones write every pixel).
      if (!columns.coded) {
        std::fill_n(out.column.view().row(y), w, kNaN);
        std::fill_n(out.gray_column.view().row(y), w, -1.f);
      }
      if (!rows_plan.coded) {
        std::fill_n(out.row.view().row(y), w, kNaN);
        std::fill_n(out.gray_row.view().row(y), w, -1.f);
      }
      if (columns.coded) {
        DecodeAxisRow<T>(columns, rows, contrast.data(), margin.data(), skip.data(), clipped.data(),
                         saturation, d.options, o, scratch, out.column.view().row(y),
                         out.gray_column.view().row(y), modulation, flags, w);
      }
      if (rows_plan.coded) {
        DecodeAxisRow<T>(rows_plan, rows, contrast.data(), margin.data(), skip.data(),
                         clipped.data(), saturation, d.options, o, scratch, out.row.view().row(y),
                         out.gray_row.view().row(y), modulation, flags, w);
      }
    }
  });
}

}  // namespace

Status DecodeOptions::Validate() const {
  return Check()
      .InRange("min_contrast_fraction", min_contrast_fraction, 0.0, 1.0)
      .InRange("min_bit_margin", min_bit_margin, 0.0, 1.0)
      .InRange("min_modulation", min_modulation, 0.0, 1.0)
      .Positive("max_phase_gray_disagreement_px", max_phase_gray_disagreement_px)
      .InOpenRange("saturation_fraction", saturation_fraction, 0.0, 1.0 + 1e-9)
      .InRange("min_unclipped_phase_fraction", min_unclipped_phase_fraction, 0.25, 1.0)
      .Done();
}

ProjectorCoordinates ProjectorCoordinates::Empty(int width, int height) {
  ProjectorCoordinates out;
  out.Reset(width, height);
  return out;
}

void ProjectorCoordinates::Reset(int width, int height) { Reset(width, height, /*fill=*/true); }

void ProjectorCoordinates::Reset(int width, int height, bool fill) {
  auto reset = [&](auto& image, auto value) {
    if (image.width() != width || image.height() != height || image.channels() != 1) {
      image = std::decay_t<decltype(image)>(width, height, 1, value);
    } else if (fill) {
      std::fill(image.values().begin(), image.values().end(), value);
    }
  };
  reset(column, kNaN);
  reset(row, kNaN);
  reset(gray_column, -1.f);
  reset(gray_row, -1.f);
  reset(modulation, 0.f);
  reset(flags, uint8_t(0));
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

Result<ProjectorCoordinates> DecodeExposure(const PatternDescriptor& d,
                                            std::span<const AnyImage* const> frames, int bit_depth,
                                            const DecodeOptions& o) {
  ProjectorCoordinates out;
  TOILE_RETURN_IF_ERROR(DecodeExposureInto(d, frames, bit_depth, o, out));
  return out;
}

Status DecodeExposureInto(const PatternDescriptor& d, std::span<const AnyImage* const> frames,
                          int bit_depth, const DecodeOptions& o, ProjectorCoordinates& out) {
  TOILE_RETURN_IF_ERROR(o.Validate());
  if (static_cast<int>(frames.size()) != d.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the pattern descriptor lists {} patterns but {} frames were given", d.size(),
                     frames.size());
  }
  if (bit_depth < 1 || bit_depth > 16)
    return MakeError(ErrorCode::kInvalidArgument, "bit depth {} is not 1 to 16", bit_depth);
  const AnyImage& first = *frames[0];
  const int w = WidthOf(first), h = HeightOf(first);
  for (size_t i = 0; i < frames.size(); ++i) {
    const AnyImage& f = *frames[i];
    if (WidthOf(f) != w || HeightOf(f) != h || DepthOf(f) != DepthOf(first) ||
        ChannelsOf(f) != ChannelsOf(first)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "frame {} is {}x{} {} with {} channels; frame 0 is {}x{} {} with {}", i,
                       WidthOf(f), HeightOf(f), ToString(DepthOf(f)), ChannelsOf(f), w, h,
                       ToString(DepthOf(first)), ChannelsOf(first));
    }
  }
  if (DepthOf(first) == PixelDepth::kF32) {
    return MakeError(ErrorCode::kUnsupported,
                     "structured-light frames must be 8- or 16-bit, not float");
  }
  // The row loops read one channel: frames with more are averaged first.
  std::vector<AnyImage> mono;
  std::vector<const AnyImage*> inputs(frames.begin(), frames.end());
  if (ChannelsOf(first) > 1) {
    for (const AnyImage* f : frames) {
      mono.push_back(
          std::visit([](const auto& im) -> AnyImage { return MeanOfChannels(im.view()); }, *f));
    }
    for (size_t i = 0; i < mono.size(); ++i) inputs[i] = &mono[i];
  }
  out.Reset(w, h, /*fill=*/false);  // every pixel of every plane is written below
  if (DepthOf(first) == PixelDepth::kU8)
    DecodeRows<uint8_t>(d, inputs, bit_depth, o, out);
  else
    DecodeRows<uint16_t>(d, inputs, bit_depth, o, out);
  return Ok();
}

void ChooseExposures(std::span<const ProjectorCoordinates> exposures, int y, int* chosen) {
  const int count = int(exposures.size()), w = exposures[0].width();
  if (count == 1) {
    std::fill_n(chosen, w, 0);
    return;
  }
  const uint8_t* flags[256];
  const float* modulation[256];
  for (int e = 0; e < count; ++e) {
    flags[e] = exposures[e].flags.view().row(y);
    modulation[e] = exposures[e].modulation.view().row(y);
  }
  for (int x = 0; x < w; ++x) {
    int best = -1, best_any = 0;
    for (int e = 0; e < count; ++e) {
      const float m = modulation[e][x];
      if (m > modulation[best_any][x]) best_any = e;
      if (flags[e][x] == kDecodeValid && (best < 0 || m > modulation[best][x])) best = e;
    }
    chosen[x] = best >= 0 ? best : best_any;
  }
}

Result<ProjectorCoordinates> MergeExposures(std::span<const ProjectorCoordinates> exposures) {
  ProjectorCoordinates out;
  TOILE_RETURN_IF_ERROR(MergeExposuresInto(exposures, out));
  return out;
}

Status MergeExposuresInto(std::span<const ProjectorCoordinates> exposures,
                          ProjectorCoordinates& out) {
  if (exposures.empty()) return MakeError(ErrorCode::kInvalidArgument, "no exposure to merge");
  const int w = exposures[0].width(), h = exposures[0].height();
  for (size_t e = 1; e < exposures.size(); ++e) {
    if (exposures[e].width() != w || exposures[e].height() != h) {
      return MakeError(ErrorCode::kInvalidArgument, "exposure {} is {}x{}, exposure 0 {}x{}", e,
                       exposures[e].width(), exposures[e].height(), w, h);
    }
  }
  out.Reset(w, h, /*fill=*/false);  // every pixel is written below
  if (out.exposure.width() != w || out.exposure.height() != h)
    out.exposure = Image<uint8_t>(w, h, 1, 0);
  const int count = int(exposures.size());
  if (count > 256)
    return MakeError(ErrorCode::kInvalidArgument, "{} exposures to merge; at most 256", count);
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    std::vector<int> chosen(w);
    for (int y = rows.begin(); y < rows.end(); ++y) {
      ChooseExposures(exposures, y, chosen.data());
      auto gather = [&](auto member, auto& plane) {
        using Value = std::remove_reference_t<decltype(*plane.data())>;
        const Value* source[256];
        for (int e = 0; e < count; ++e) source[e] = (exposures[e].*member).view().row(y);
        Value* out_row = plane.view().row(y);
        for (int x = 0; x < w; ++x) out_row[x] = source[chosen[x]][x];
      };
      gather(&ProjectorCoordinates::column, out.column);
      gather(&ProjectorCoordinates::row, out.row);
      gather(&ProjectorCoordinates::gray_column, out.gray_column);
      gather(&ProjectorCoordinates::gray_row, out.gray_row);
      gather(&ProjectorCoordinates::modulation, out.modulation);
      gather(&ProjectorCoordinates::flags, out.flags);
      uint8_t* exposure_row = out.exposure.view().row(y);
      for (int x = 0; x < w; ++x) exposure_row[x] = uint8_t(exposures[chosen[x]].exposure_index);
    }
  });
  return Ok();
}

}  // namespace toile::processing
