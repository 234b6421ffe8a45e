// Structured-light pattern sequences for any projector resolution: white and black references,
// Gray code for columns and for rows (each bit with its inverse), and N-step phase shift.
// A PatternDescriptor describes the sequence exactly and goes into the recording, so that
// decoding never guesses what was projected.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "toile/core/config.h"
#include "toile/core/image.h"

namespace toile::processing {

enum class PatternKind { kWhite, kBlack, kGray, kGrayInverse, kPhase };
enum class PatternAxis { kNone, kColumns, kRows };

struct PatternOptions {
  int width = 1280;  // projector resolution
  int height = 800;
  bool columns = true;      // code projector columns (vertical stripes)
  bool rows = true;         // code projector rows (horizontal stripes)
  int phase_steps = 8;      // N >= 4 shifts per axis; 0 for Gray code alone
  int phase_period_px = 8;  // a power of two: the width of a Gray stripe at that level
  int white_level = 255;
  int black_level = 0;

  template <typename V>
  void Fields(V& v) {
    v("width", width);
    v("height", height);
    v("columns", columns);
    v("rows", rows);
    v("phase_steps", phase_steps);
    v("phase_period_px", phase_period_px);
    v("white_level", white_level);
    v("black_level", black_level);
  }
  Status Validate() const;
};

struct PatternInfo {
  int index = 0;
  PatternKind kind = PatternKind::kWhite;
  PatternAxis axis = PatternAxis::kNone;
  int bit = -1;    // Gray code: bit number, most significant first (0 = coarsest)
  int shift = -1;  // phase: step number 0..N-1 (phase offset 2 pi shift / N)
};

struct PatternDescriptor {
  PatternOptions options;
  int column_bits = 0;  // Gray code bits for columns: ceil(log2(width))
  int row_bits = 0;
  std::vector<PatternInfo> patterns;

  int size() const { return static_cast<int>(patterns.size()); }
  // The index of a pattern, or -1.
  int Find(PatternKind kind, PatternAxis axis = PatternAxis::kNone, int bit = -1,
           int shift = -1) const;
  nlohmann::json ToJson() const;
  static Result<PatternDescriptor> FromJson(const nlohmann::json& json);
};

Result<PatternDescriptor> DescribePatterns(const PatternOptions& options);

// The 8-bit image of pattern `index`.
Image<uint8_t> RenderPattern(const PatternDescriptor& descriptor, int index);

// What pattern `index` shows at projector position (column, row), sub-pixel, in [0, 1]
// (0 black, 1 white): the Gray bit of the projector pixel there, or the phase's sinusoid at
// that exact position. RenderPattern samples it at the pixel centres.
double PatternLevelAt(const PatternDescriptor& descriptor, int index, double column, double row);

// The binary-reflected Gray code of `value`, and its inverse.
constexpr uint32_t ToGray(uint32_t value) { return value ^ (value >> 1); }
constexpr uint32_t FromGray(uint32_t gray) {
  uint32_t value = gray;
  for (uint32_t shift = 1; shift < 32; shift <<= 1) value ^= value >> shift;
  return value;
}

}  // namespace toile::processing

template <>
struct toile::EnumNames<toile::processing::PatternKind> {
  using K = toile::processing::PatternKind;
  static constexpr std::pair<K, std::string_view> kValues[] = {{K::kWhite, "white"},
                                                               {K::kBlack, "black"},
                                                               {K::kGray, "gray"},
                                                               {K::kGrayInverse, "gray-inverse"},
                                                               {K::kPhase, "phase"}};
};
template <>
struct toile::EnumNames<toile::processing::PatternAxis> {
  using A = toile::processing::PatternAxis;
  static constexpr std::pair<A, std::string_view> kValues[] = {
      {A::kNone, "none"}, {A::kColumns, "columns"}, {A::kRows, "rows"}};
};
