#include "toile/processing/heightfield/relief.h"

#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/validate.h"
#include "toile/processing/colour_map.h"

namespace toile::processing {
namespace {

// `significant` grown by `margin` texels (8-connected).
Image<uint8_t> Grown(const Image<uint8_t>& significant, int margin) {
  Image<uint8_t> grown = significant.Clone();
  if (margin > 0) {
    cv::Mat m = ToMat(grown);
    cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)), cv::Point(-1, -1),
               margin);
  }
  return grown;
}

// The 8-connected components of `mask` of at least `min_area` texels that hold a pixel of
// `touching`.
Image<uint8_t> KeepComponents(const Image<uint8_t>& mask, int min_area,
                              const Image<uint8_t>& touching) {
  const int w = mask.width(), h = mask.height();
  cv::Mat labels, stats, centroids;
  const int count =
      cv::connectedComponentsWithStats(ToMat(mask), labels, stats, centroids, 8, CV_32S);
  std::vector<uint8_t> keep(size_t(count), 0);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const int label = labels.at<int>(j, i);
      if (label > 0 && touching(i, j) && stats.at<int>(label, cv::CC_STAT_AREA) >= min_area)
        keep[size_t(label)] = 1;
    }
  Image<uint8_t> out(w, h, 1, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) out(i, j) = keep[size_t(labels.at<int>(j, i))] ? 255 : 0;
  return out;
}

bool CellHolds(const Image<uint8_t>& mask, int u, int v, int n) {
  for (int j = v; j < std::min(v + n, mask.height()); ++j)
    for (int i = u; i < std::min(u + n, mask.width()); ++i)
      if (mask(i, j)) return true;
  return false;
}

Image<uint8_t> HeightColours(const Heightfield& hf) {
  Image<float> level(hf.width(), hf.height_texels(), 1, 0.f);
  const float top = std::max(hf.max_height_mm, 1e-6f);
  for (int j = 0; j < hf.height_texels(); ++j)
    for (int i = 0; i < hf.width(); ++i)
      if (hf.valid(i, j)) level(i, j) = hf.height(i, j) / top;
  return TurboColours(level, hf.valid);
}

}  // namespace

Status ReliefOptions::Validate() const {
  return Check()
      .InOpenRange("delta0", delta0, 0.0, 1.0)
      .NonNegative("min_relief_mm", min_relief_mm)
      .InRange("cell_texels", cell_texels, 2, 1 << 16)
      .NonNegative("min_component_texels", min_component_texels)
      .InRange("margin_texels", margin_texels, 0, 64)
      .NonNegative("margin_mm", margin_mm)
      .Done();
}

Result<Relief> ClassifyRelief(const Heightfield& hf, const ReliefOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const int w = hf.width(), h = hf.height_texels();
  if (w == 0 || h == 0) return MakeError(ErrorCode::kInvalidArgument, "the heightfield is empty");
  Relief r;
  r.options = options;
  r.bump_plane_mm =
      std::max(float(options.delta0 * hf.max_height_mm), float(options.min_relief_mm));
  r.above = Image<uint8_t>(w, h, 1, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      r.above(i, j) = hf.valid(i, j) && hf.height(i, j) > r.bump_plane_mm ? 255 : 0;
  // Small connected components are scanner noise.
  r.significant = KeepComponents(r.above, options.min_component_texels, r.above);
  // Hysteresis: the components above bump - margin that reach above the bump plane and are not
  // small (relief whose peaks the scan's noise or resampling brought just under the plane is
  // still relief), then the spatial margin.
  Image<uint8_t> low(w, h, 1, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      low(i, j) =
          hf.valid(i, j) && hf.height(i, j) > r.bump_plane_mm - float(options.margin_mm) ? 255 : 0;
  r.boxed =
      Grown(KeepComponents(low, options.min_component_texels, r.above), options.margin_texels);
  const int n = options.cell_texels;
  for (int v = 0; v < h; v += n)
    for (int u = 0; u < w; u += n) {
      if (!CellHolds(r.boxed, u, v, n)) continue;
      ReliefBox box;
      box.u = u;
      box.v = v;
      box.width = std::min(n, w - u);
      box.height = std::min(n, h - v);
      box.bottom_mm = r.bump_plane_mm;
      box.top_mm = hf.max_height_mm;
      box.hmax_mm = -std::numeric_limits<float>::infinity();
      for (int j = v; j < v + box.height; ++j)
        for (int i = u; i < u + box.width; ++i)
          if (hf.valid(i, j) && hf.height(i, j) > box.hmax_mm) {
            box.hmax_mm = hf.height(i, j);
            box.umax = i;
            box.vmax = j;
          }
      if (!std::isfinite(box.hmax_mm)) box.hmax_mm = r.bump_plane_mm;
      r.boxes.push_back(box);
    }
  return r;
}

size_t CountBoxes(const Relief& relief, int cell_texels) {
  const Image<uint8_t>& boxed = relief.boxed;
  size_t count = 0;
  for (int v = 0; v < boxed.height(); v += cell_texels)
    for (int u = 0; u < boxed.width(); u += cell_texels)
      count += CellHolds(boxed, u, v, cell_texels);
  return count;
}

Status WriteRelief(const std::filesystem::path& path, const Relief& relief) {
  nlohmann::json doc;
  doc["kind"] = "toile-relief";
  doc["version"] = 1;
  doc["delta0"] = relief.options.delta0;
  doc["min_relief_mm"] = relief.options.min_relief_mm;
  doc["cell_texels"] = relief.options.cell_texels;
  doc["min_component_texels"] = relief.options.min_component_texels;
  doc["margin_texels"] = relief.options.margin_texels;
  doc["margin_mm"] = relief.options.margin_mm;
  doc["bump_plane_mm"] = relief.bump_plane_mm;
  nlohmann::json boxes = nlohmann::json::array();
  for (const ReliefBox& b : relief.boxes) {
    boxes.push_back({{"u", b.u},
                     {"v", b.v},
                     {"width", b.width},
                     {"height", b.height},
                     {"bottom_mm", b.bottom_mm},
                     {"top_mm", b.top_mm},
                     {"hmax_mm", b.hmax_mm},
                     {"umax", b.umax},
                     {"vmax", b.vmax}});
  }
  doc["boxes"] = std::move(boxes);
  return WriteFileAtomic(path, std::string_view(doc.dump(1) + "\n"));
}

Status WriteHeightfieldFigures(const std::filesystem::path& directory,
                               const CanvasExtraction& extraction, const Relief& relief) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const Heightfield& hf = extraction.heightfield;
  const Image<uint8_t> heights = HeightColours(hf);
  auto height_key = [&](const Image<uint8_t>& picture, std::string_view what) {
    return WithColourBar(UpsideUp(picture), fmt::format("height above the canvas (mm){}", what),
                         "0", fmt::format("{:.3f}", hf.max_height_mm));
  };
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "heights.png", height_key(heights, "").view(), Durability::kNone));
  auto binary_key = [&](const Image<uint8_t>& picture, std::string white) {
    return WithLegend(UpsideUp(picture), "",
                      {{std::move(white), {255, 255, 255}}, {"below, or no height", {0, 0, 0}}});
  };
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "threshold.png",
                 binary_key(relief.above,
                            fmt::format("above the bump plane ({:.3f} mm)", relief.bump_plane_mm))
                     .view(),
                 Durability::kNone));
  TOILE_RETURN_IF_ERROR(WriteImage(
      directory / "significant.png",
      binary_key(relief.significant, "significant relief (boxed)").view(), Durability::kNone));
  Image<uint8_t> boxes = heights.Clone();
  {
    cv::Mat m = ToMat(boxes);
    for (const ReliefBox& b : relief.boxes) {
      cv::rectangle(m, cv::Rect(b.u, b.v, b.width, b.height), cv::Scalar(255, 255, 255), 1);
    }
  }
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "boxes.png",
                 height_key(boxes, fmt::format("; {} boxes in white", relief.boxes.size())).view(),
                 Durability::kNone));
  // On the camera grid: the first heights in grey with the canvas in green, and the gradient.
  const int w = extraction.mask.width(), h = extraction.mask.height();
  Image<uint8_t> mask(w, h, 3, uint8_t(0)), gradient(w, h, 1, uint8_t(0));
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (float v : extraction.first_heights.values())
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  const float limit = 0.5f;  // mm per pixel shown as white
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = extraction.first_heights(x, y);
      const uint8_t grey =
          std::isfinite(v) && hi > lo ? uint8_t(40 + 180 * (v - lo) / (hi - lo)) : 0;
      const bool canvas = extraction.mask(x, y) != 0;
      mask(x, y, 0) = canvas ? grey / 2 : grey;
      mask(x, y, 1) = canvas ? uint8_t(std::min(255, grey / 2 + 120)) : grey;
      mask(x, y, 2) = canvas ? grey / 2 : grey;
      const float g = extraction.gradient(x, y);
      gradient(x, y) = std::isfinite(g) ? uint8_t(std::clamp(255 * g / limit, 0.f, 255.f)) : 0;
    }
  TOILE_RETURN_IF_ERROR(WriteImage(
      directory / "canvas_mask.png",
      WithLegend(
          mask, "the camera's view: heights in grey (first frame)",
          {{"the canvas found", {60, 180, 60}}, {"frame, wall (not canvas)", {150, 150, 150}}})
          .view(),
      Durability::kNone));
  return WriteImage(
      directory / "gradient.png",
      WithLegend(gradient, fmt::format("height gradient: white {} mm a pixel or more", limit),
                 {{"flat", {0, 0, 0}}, {"steep", {255, 255, 255}}})
          .view(),
      Durability::kNone);
}

}  // namespace toile::processing
