#include "scan_frames.h"

#include <algorithm>
#include <cmath>

namespace toile::processing {
namespace {

// Colour plane (ox, oy) of a mosaic (every other pixel from (ox, oy)) at pixel position (x, y).
float LatticeSample(const Image<float>& f, int ox, int oy, double x, double y, float& peak) {
  const int lw = (f.width() - ox + 1) / 2, lh = (f.height() - oy + 1) / 2;
  const double u = std::clamp((x - ox) / 2, 0.0, lw - 1.0),
               v = std::clamp((y - oy) / 2, 0.0, lh - 1.0);
  const int u0 = std::max(0, std::min(int(u), lw - 2)), v0 = std::max(0, std::min(int(v), lh - 2));
  const int u1 = std::min(u0 + 1, lw - 1), v1 = std::min(v0 + 1, lh - 1);
  const float fu = float(u - u0), fv = float(v - v0);
  const float a = f(ox + 2 * u0, oy + 2 * v0, 0), b = f(ox + 2 * u1, oy + 2 * v0, 0),
              c = f(ox + 2 * u0, oy + 2 * v1, 0), d = f(ox + 2 * u1, oy + 2 * v1, 0);
  peak = std::max({peak, a, b, c, d});
  return (1 - fv) * ((1 - fu) * a + fu * b) + fv * ((1 - fu) * c + fu * d);
}

}  // namespace

Result<ScanLights> ReadScanLights(const Recording& rec, const RigCalibration& calibration) {
  const std::string where = rec.directory.string();
  if (!calibration.arm) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the calibration has no arm (the lamp's positions): run `toile calibrate arm` "
                     "first");
  }
  const double default_setting =
      calibration.radiometry ? calibration.radiometry->lamp_intensity : 1.0;
  ScanLights out;
  std::map<int, ScanLight> by_index;
  for (const EventDoc& e : rec.events) {
    if (e.stream != "reflectance" || e.frame.empty()) continue;
    const std::string kind = e.data.value("kind", "lamp");
    const int exposure_index = e.data.value("exposure_index", 0);
    const double exposure = e.data.value("exposure_us", 0.0);
    if (kind == "ambient") {
      out.ambient[exposure_index] = &e;
      continue;
    }
    if (!e.data.contains("light_index") || !e.data.contains("arm") || !(exposure > 0)) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: reflectance event {} lacks its light_index, arm position or exposure: "
                       "is this a reflectance scan?",
                       where, e.seq_num);
    }
    ScanLight& light = by_index[e.data["light_index"].get<int>()];
    light.light_index = e.data["light_index"].get<int>();
    light.setting = e.data.value("lamp_intensity", default_setting);
    light.lamp = calibration.arm->LampPosition(e.data["arm"].value("azimuth_deg", 0.0),
                                               e.data["arm"].value("elevation_deg", 0.0));
    light.exposures.push_back({&e, exposure, exposure_index});
    out.longest_exposure_us = std::max(out.longest_exposure_us, exposure);
  }
  if (by_index.empty()) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no reflectance stream with lamp frames: scan the reflectance (`toile sim "
                     "scan` or the rig's reflectance plan)",
                     where);
  }
  for (auto& [index, light] : by_index) {
    std::sort(light.exposures.begin(), light.exposures.end(),
              [](const auto& a, const auto& b) { return a.exposure_us > b.exposure_us; });
    out.lights.push_back(std::move(light));
  }
  return out;
}

Result<ScanFrame> LoadScanFrame(const Recording& rec, const EventDoc& e,
                                const PinholeIntrinsics& camera) {
  TOILE_ASSIGN_OR_RETURN(AnyImage image, rec.LoadFrame(e));
  if (WidthOf(image) != camera.width || HeightOf(image) != camera.height) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: frame '{}' is {}x{}, the calibrated camera {}x{}: wrong calibration?",
                     rec.directory.string(), e.frame, WidthOf(image), HeightOf(image), camera.width,
                     camera.height);
  }
  ScanFrame f;
  f.layout = ColourLayoutOf(image, e.data.value("pixel_format", ""));
  f.pixels = FloatOf(image);
  return f;
}

float ColourSample(const Image<float>& f, ColourLayout layout, int c, double x, double y,
                   float& peak) {
  if (layout == ColourLayout::kMosaic) {
    if (c == 0) return LatticeSample(f, 0, 0, x, y, peak);
    if (c == 2) return LatticeSample(f, 1, 1, x, y, peak);
    return 0.5f * (LatticeSample(f, 1, 0, x, y, peak) + LatticeSample(f, 0, 1, x, y, peak));
  }
  const int channel = layout == ColourLayout::kRgb ? c : 0;
  const int x0 = std::clamp(int(std::floor(x)), 0, f.width() - 2),
            y0 = std::clamp(int(std::floor(y)), 0, f.height() - 2);
  const float fx = float(std::clamp(x - x0, 0.0, 1.0)), fy = float(std::clamp(y - y0, 0.0, 1.0));
  const float a = f(x0, y0, channel), b = f(x0 + 1, y0, channel), cc = f(x0, y0 + 1, channel),
              d = f(x0 + 1, y0 + 1, channel);
  peak = std::max({peak, a, b, cc, d});
  return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * cc + fx * d);
}

MergedColour MergeColour(const ScanLight& light, const std::vector<ScanFrame>& frames,
                         const std::map<int, ScanFrame>& ambient, const LinearResponse& linear,
                         float saturation_dn, double min_signal_dn, int c, double x, double y) {
  MergedColour out;
  out.saturated = true;
  for (size_t e = 0; e < frames.size(); ++e) {
    float peak = 0;
    const float raw = ColourSample(frames[e].pixels, frames[e].layout, c, x, y, peak);
    if (peak >= saturation_dn) continue;
    out.saturated = false;
    double value = linear(raw);
    if (auto a = ambient.find(light.exposures[e].index); a != ambient.end()) {
      float unused = 0;
      value -= linear(ColourSample(a->second.pixels, a->second.layout, c, x, y, unused));
    }
    out.dark = value < min_signal_dn;
    out.radiance = float(value / light.exposures[e].exposure_us);
    return out;
  }
  return out;
}

}  // namespace toile::processing
