#include "toile/processing/structured_light/patterns.h"

#include <bit>
#include <cmath>
#include <numbers>

#include "toile/core/validate.h"

namespace toile::processing {
namespace {

int BitsFor(int size) { return size <= 1 ? 1 : std::bit_width(static_cast<unsigned>(size - 1)); }

}  // namespace

Status PatternOptions::Validate() const {
  return Check()
      .InRange("width", width, 8, 16384)
      .InRange("height", height, 8, 16384)
      .That(columns || rows, "columns", "at least one of columns and rows must be coded")
      .That(phase_steps == 0 || (phase_steps >= 4 && phase_steps <= 32), "phase_steps",
            fmt::format("= {}: must be 0 (Gray code only) or from 4 to 32", phase_steps))
      .That(phase_period_px >= 4 && std::has_single_bit(unsigned(phase_period_px)),
            "phase_period_px",
            fmt::format("= {}: must be a power of two, at least 4", phase_period_px))
      .InRange("white_level", white_level, 1, 255)
      .InRange("black_level", black_level, 0, 254)
      .That(black_level < white_level, "white_level", "must be above black_level")
      .Done();
}

int PatternDescriptor::Find(PatternKind kind, PatternAxis axis, int bit, int shift) const {
  for (const auto& p : patterns) {
    if (p.kind == kind && p.axis == axis && p.bit == bit && p.shift == shift) return p.index;
  }
  return -1;
}

Result<PatternDescriptor> DescribePatterns(const PatternOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  PatternDescriptor d;
  d.options = options;
  d.column_bits = options.columns ? BitsFor(options.width) : 0;
  d.row_bits = options.rows ? BitsFor(options.height) : 0;
  auto add = [&](PatternKind kind, PatternAxis axis, int bit, int shift) {
    d.patterns.push_back({static_cast<int>(d.patterns.size()), kind, axis, bit, shift});
  };
  add(PatternKind::kWhite, PatternAxis::kNone, -1, -1);
  add(PatternKind::kBlack, PatternAxis::kNone, -1, -1);
  for (auto [axis, bits] : {std::pair{PatternAxis::kColumns, d.column_bits},
                            std::pair{PatternAxis::kRows, d.row_bits}}) {
    for (int bit = 0; bit < bits; ++bit) {
      add(PatternKind::kGray, axis, bit, -1);
      add(PatternKind::kGrayInverse, axis, bit, -1);
    }
  }
  for (auto [axis, on] : {std::pair{PatternAxis::kColumns, options.columns},
                          std::pair{PatternAxis::kRows, options.rows}}) {
    if (!on) continue;
    for (int shift = 0; shift < options.phase_steps; ++shift)
      add(PatternKind::kPhase, axis, -1, shift);
  }
  return d;
}

double PatternLevelAt(const PatternDescriptor& d, int index, double column, double row) {
  const PatternOptions& o = d.options;
  const PatternInfo& info = d.patterns.at(static_cast<size_t>(index));
  const double coordinate = info.axis == PatternAxis::kRows ? row : column;
  const int bits = info.axis == PatternAxis::kRows ? d.row_bits : d.column_bits;
  switch (info.kind) {
    case PatternKind::kWhite:
      return 1;
    case PatternKind::kBlack:
      return 0;
    case PatternKind::kGray:
    case PatternKind::kGrayInverse: {
      const bool on =
          (ToGray(uint32_t(std::max(0L, std::lround(coordinate)))) >> (bits - 1 - info.bit)) & 1u;
      return (info.kind == PatternKind::kGray) == on ? 1 : 0;
    }
    case PatternKind::kPhase:
      // Phase 0 at the centre of each period's first pixel.
      return 0.5 + 0.5 * std::cos(2 * std::numbers::pi *
                                  ((coordinate + 0.5) / o.phase_period_px -
                                   double(info.shift) / o.phase_steps));
  }
  return 0;
}

Image<uint8_t> RenderPattern(const PatternDescriptor& d, int index) {
  const PatternOptions& o = d.options;
  Image<uint8_t> image(o.width, o.height, 1);
  for (int y = 0; y < o.height; ++y) {
    uint8_t* row = image.view().row(y);
    for (int x = 0; x < o.width; ++x) {
      row[x] = static_cast<uint8_t>(std::lround(
          o.black_level + (o.white_level - o.black_level) * PatternLevelAt(d, index, x, y)));
    }
  }
  return image;
}

nlohmann::json PatternDescriptor::ToJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : patterns) {
    nlohmann::json item = {
        {"index", p.index}, {"kind", EnumToString(p.kind)}, {"axis", EnumToString(p.axis)}};
    if (p.bit >= 0) item["bit"] = p.bit;
    if (p.shift >= 0) item["shift"] = p.shift;
    list.push_back(item);
  }
  return {{"type", "toile-structured-light"},
          {"version", 1},
          {"options", toile::ToJson(options)},
          {"column_bits", column_bits},
          {"row_bits", row_bits},
          {"patterns", list}};
}

Result<PatternDescriptor> PatternDescriptor::FromJson(const nlohmann::json& json) {
  if (!json.is_object() || json.value("type", "") != "toile-structured-light") {
    return MakeError(ErrorCode::kCorrupt,
                     "not a structured-light pattern descriptor (type 'toile-structured-light')");
  }
  TOILE_ASSIGN_OR_RETURN(ConfigNode node,
                         ConfigNode::FromJson(json.value("options", nlohmann::json::object()),
                                              "pattern descriptor options"));
  TOILE_ASSIGN_OR_RETURN(PatternOptions options, ReadConfig<PatternOptions>(node));
  TOILE_ASSIGN_OR_RETURN(PatternDescriptor d, DescribePatterns(options));
  // The listed patterns must be exactly what these options generate.
  if (!json.contains("patterns") || !json["patterns"].is_array() ||
      json["patterns"].size() != d.patterns.size()) {
    return MakeError(
        ErrorCode::kCorrupt, "pattern descriptor lists {} patterns; its options generate {}",
        json.contains("patterns") && json["patterns"].is_array() ? json["patterns"].size() : 0,
        d.patterns.size());
  }
  for (size_t i = 0; i < d.patterns.size(); ++i) {
    const auto& item = json["patterns"][i];
    const auto& p = d.patterns[i];
    if (!item.is_object() || item.value("index", -1) != p.index ||
        item.value("kind", "") != EnumToString(p.kind) ||
        item.value("axis", "") != EnumToString(p.axis) || item.value("bit", -1) != p.bit ||
        item.value("shift", -1) != p.shift) {
      return MakeError(ErrorCode::kCorrupt,
                       "pattern descriptor entry {} does not match its options", i);
    }
  }
  return d;
}

}  // namespace toile::processing
