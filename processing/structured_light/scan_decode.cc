#include "toile/processing/structured_light/scan_decode.h"

#include <tbb/parallel_for.h>

#include <map>
#include <optional>

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::processing {
namespace {

// Pixels where any channel of the white frame reaches `saturation`: no pattern lights a point
// more than the white one, so saturation shows there first, and in the brightest channel.
template <typename T>
void FlagSaturated(const Image<T>& white, float saturation, Image<uint8_t>& flags) {
  const int c = white.channels();
  for (int y = 0; y < white.height(); ++y) {
    const T* in = white.view().row(y);
    for (int x = 0; x < white.width(); ++x) {
      T m = 0;
      for (int k = 0; k < c; ++k) m = std::max(m, in[x * c + k]);
      if (float(m) >= saturation) flags(x, y) |= kDecodeSaturated;
    }
  }
}

// The one channel the decoder reads. A Bayer camera's frame (a mosaic, or debayered by its
// driver) gives each pixel its own sample, the colour its filter passes: demosaicked colour
// would mix neighbours across the stripe edges, and the decoder's tests are relative to each
// pixel's white and black, whatever its colour. Other colour frames give their channels' mean.
AnyImage DecoderInput(const AnyImage& frame, bool bayer) {
  return std::visit(
      [bayer](const auto& im) -> AnyImage {
        using T = typename std::decay_t<decltype(im)>::value_type;
        if constexpr (std::same_as<T, float>) {
          return Image<T>();
        } else {
          if (bayer && im.channels() == 3) return SampledMosaic<T>(im.view());
          return MeanOfChannels(im.view());
        }
      },
      frame);
}

}  // namespace

Status StructuredLightOptions::Validate() const {
  return Check()
      .Nested("decode", decode.Validate())
      .Nested("triangulation", triangulation.Validate())
      .Done();
}

Result<GeometryDecode> DecodeGeometryScan(const Recording& rec, const DecodeOptions& options,
                                          const std::function<void(int, int)>& progress,
                                          std::stop_token stop) {
  return DecodeStructuredLightStream(rec, "geometry", {}, options, progress, stop);
}

Result<GeometryDecode> DecodeStructuredLightStream(
    const Recording& rec, std::string_view stream_name,
    const std::function<bool(const EventDoc&)>& select, const DecodeOptions& options,
    const std::function<void(int, int)>& progress, std::stop_token stop) {
  const std::string where = fmt::format("recording '{}'", rec.directory.string());
  const DescriptorDoc* stream = rec.FindStream(stream_name);
  if (!stream)
    return MakeError(ErrorCode::kNotFound, "{}: no '{}' stream (is it a {} scan?)", where,
                     stream_name, stream_name);
  if (!stream->configuration.contains("patterns")) {
    return MakeError(ErrorCode::kCorrupt, "{}: the {} stream does not describe its patterns", where,
                     stream_name);
  }
  auto descriptor = PatternDescriptor::FromJson(stream->configuration["patterns"]);
  if (!descriptor)
    return std::unexpected(
        descriptor.error().WithContext(fmt::format("{}, {} stream", where, stream_name)));
  GeometryDecode out;
  out.descriptor = *descriptor;
  // exposure index -> pattern index -> event
  std::map<int, std::map<int, const EventDoc*>> events;
  std::map<int, double> exposure_us;
  int bit_depth = 0;
  for (const auto& e : rec.events) {
    if (e.stream != stream_name || (select && !select(e))) continue;
    if (!e.data.contains("pattern_index") || !e.data.contains("exposure_index") ||
        !e.data["pattern_index"].is_number_integer() ||
        !e.data["exposure_index"].is_number_integer()) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: event {} (step '{}') lacks its pattern_index or exposure_index", where,
                       e.seq_num, e.step_id);
    }
    const int pattern = e.data["pattern_index"], exposure = e.data["exposure_index"];
    if (pattern < 0 || pattern >= descriptor->size()) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: event {} shows pattern {}, the descriptor lists {}", where, e.seq_num,
                       pattern, descriptor->size());
    }
    events[exposure][pattern] = &e;  // a pattern captured twice (a retry): the last one counts
    exposure_us[exposure] = e.data.value("exposure_us", 0.0);
    bit_depth = std::max(bit_depth, e.data.value("bit_depth", 0));
  }
  if (events.empty())
    return MakeError(ErrorCode::kNotFound, "{}: the {} stream holds no frame to decode", where,
                     stream_name);
  if (bit_depth == 0) bit_depth = 16;
  const int total = int(events.size()) * descriptor->size();
  int done = 0;
  for (const auto& [exposure, patterns] : events) {
    if (int(patterns.size()) != descriptor->size()) {
      for (int i = 0; i < descriptor->size(); ++i) {
        if (!patterns.contains(i)) {
          return MakeError(ErrorCode::kNotFound,
                           "{}: exposure {} has no frame of pattern {} (of {})", where, exposure, i,
                           descriptor->size());
        }
      }
    }
    if (stop.stop_requested())
      return MakeError(ErrorCode::kCancelled, "{}: decoding cancelled", where);
    // The exposure's frames read (PNG decoded) in parallel, then checked in order.
    std::vector<std::pair<int, const EventDoc*>> ordered(patterns.begin(), patterns.end());
    std::vector<Result<AnyImage>> loaded(ordered.size());
    tbb::parallel_for(size_t(0), ordered.size(),
                      [&](size_t i) { loaded[i] = rec.LoadFrame(*ordered[i].second); });
    std::vector<AnyImage> frames;
    frames.reserve(patterns.size());
    std::optional<AnyImage> white;
    int width = -1, height = -1;
    PixelDepth depth = PixelDepth::kU16;
    for (size_t i = 0; i < ordered.size(); ++i) {
      const auto& [index, event] = ordered[i];
      TOILE_ASSIGN_OR_RETURN(AnyImage image, std::move(loaded[i]));
      if (width < 0) {
        width = WidthOf(image);
        height = HeightOf(image);
        depth = DepthOf(image);
      } else if (WidthOf(image) != width || HeightOf(image) != height || DepthOf(image) != depth) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "{}: frame '{}' is {}x{} {}; the scan's frames are {}x{} {}", where,
                         event->frame, WidthOf(image), HeightOf(image), ToString(DepthOf(image)),
                         width, height, ToString(depth));
      }
      if (depth == PixelDepth::kF32) {
        return MakeError(ErrorCode::kUnsupported,
                         "{}: frame '{}' is float; structured light needs 8- or 16-bit frames",
                         where, event->frame);
      }
      const bool bayer =
          options.bayer_samples &&
          (event->data.value("debayered", false) ||
           (ChannelsOf(image) == 1 && IsBayerFormat(event->data.value("pixel_format", ""))));
      frames.push_back(DecoderInput(image, bayer));
      if (index == descriptor->Find(PatternKind::kWhite) && !bayer) white = std::move(image);
      if (progress) progress(++done, total);
    }
    std::vector<const AnyImage*> luma;
    luma.reserve(frames.size());
    for (const auto& f : frames) luma.push_back(&f);
    auto decoded = DecodeExposure(*descriptor, luma, bit_depth, options);
    if (!decoded)
      return std::unexpected(
          decoded.error().WithContext(fmt::format("{}, exposure {}", where, exposure)));
    // Saturation is judged on the brightest channel, not on the mean (a Bayer frame's decode
    // judged each pixel's own sample already).
    if (white) {
      const float saturation = float(options.saturation_fraction * ((1 << bit_depth) - 1));
      std::visit(
          [&](const auto& im) {
            using T = typename std::decay_t<decltype(im)>::value_type;
            if constexpr (!std::same_as<T, float>) FlagSaturated(im, saturation, decoded->flags);
          },
          *white);
    }
    decoded->exposure_index = exposure;
    out.exposures_us.push_back(exposure_us[exposure]);
    out.per_exposure.push_back(std::move(*decoded));
  }
  TOILE_ASSIGN_OR_RETURN(out.merged, MergeExposures(out.per_exposure));
  size_t valid = 0;
  for (uint8_t f : out.merged.flags.values()) valid += f == kDecodeValid;
  if (valid == 0) {
    Logger("processing.decode")
        ->warn("{}: no pixel decodes (an all-black capture, or the projector off?)", where);
  }
  return out;
}

}  // namespace toile::processing
