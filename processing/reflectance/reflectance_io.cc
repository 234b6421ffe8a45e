#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "toile/core/config.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/reflectance/reflectance.h"

namespace toile::processing {
namespace {

using D = ReflectanceDirectory;

Image<uint8_t> Upright(Image<uint8_t> picture, MapRows rows) {
  return rows == MapRows::kUp ? UpsideUp(picture) : std::move(picture);
}

// sRGB picture of RGB values times `scale`.
Image<uint8_t> SrgbPicture(const Image<float>& rgb, double scale, MapRows rows) {
  Image<uint8_t> out(rgb.width(), rgb.height(), 3, uint8_t(0));
  for (int y = 0; y < rgb.height(); ++y)
    for (int x = 0; x < rgb.width(); ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = rgb(x, y, c);
        if (!std::isfinite(v)) continue;
        out(x, y, c) = uint8_t(std::lround(255 * SrgbEncode(double(v) * scale)));
      }
  return Upright(std::move(out), rows);
}

// Turbo picture of one channel mapped by `level` to [0, 1].
template <typename Level>
Image<uint8_t> TurboPicture(const Image<float>& values, int channel, const Image<uint8_t>& valid,
                            MapRows rows, Level level) {
  Image<float> l(values.width(), values.height(), 1, 0.f);
  for (int y = 0; y < values.height(); ++y)
    for (int x = 0; x < values.width(); ++x) {
      const float v = values(x, y, channel);
      l(x, y) = std::isfinite(v) ? float(level(v)) : 0.f;
    }
  return Upright(TurboColours(l, valid), rows);
}

}  // namespace

Status WriteReflectanceMaps(const std::filesystem::path& directory, const ReflectanceMaps& m) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  ExrWriteOptions exr;
  exr.attributes["toile:kind"] = "reflectance";
  exr.attributes["toile:units"] = "1/sr";
  TOILE_RETURN_IF_ERROR(WriteExr(directory / D::kRhoD, m.rho_d.view(), {"R", "G", "B"}, exr));
  TOILE_RETURN_IF_ERROR(WriteExr(directory / D::kRhoS, m.rho_s.view(), {"R", "G", "B"}, exr));
  TOILE_RETURN_IF_ERROR(
      WriteExr(directory / D::kLobe, m.lobe.view(), {"Cx", "Cy", "Cz", "k"}, exr));
  Image<float> fitted(m.fitted.width(), m.fitted.height(), 1);
  for (size_t i = 0; i < fitted.size(); ++i) fitted.values()[i] = m.fitted.values()[i] ? 1.f : 0.f;
  std::vector<ExrPlane> planes{{"residual", m.residual.view(), 0},
                               {"samples", m.samples.view(), 0},
                               {"fitted", fitted.view(), 0}};
  if (m.holdout_rms.width() > 0) planes.push_back({"holdout_rms", m.holdout_rms.view(), 0});
  TOILE_RETURN_IF_ERROR(WriteExrPlanes(directory / D::kFit, planes, exr));
  if (m.normal.width() > 0) {
    ExrWriteOptions normals;
    normals.attributes["toile:kind"] = "photometric-normals";
    normals.attributes["toile:frame"] = "canvas";
    TOILE_RETURN_IF_ERROR(
        WriteExr(directory / D::kNormals, m.normal.view(), {"nx", "ny", "nz"}, normals));
  }
  return Ok();
}

Result<ReflectanceMaps> ReadReflectanceMaps(const std::filesystem::path& directory) {
  ReflectanceMaps m;
  TOILE_ASSIGN_OR_RETURN(ExrImage rho_d, ReadExr(directory / D::kRhoD, {"R", "G", "B"}));
  TOILE_ASSIGN_OR_RETURN(ExrImage rho_s, ReadExr(directory / D::kRhoS, {"R", "G", "B"}));
  TOILE_ASSIGN_OR_RETURN(ExrImage lobe, ReadExr(directory / D::kLobe, {"Cx", "Cy", "Cz", "k"}));
  m.rho_d = std::move(rho_d.pixels);
  m.rho_s = std::move(rho_s.pixels);
  m.lobe = std::move(lobe.pixels);
  const std::filesystem::path fit = directory / D::kFit;
  std::error_code ec;
  if (std::filesystem::exists(fit, ec)) {
    TOILE_ASSIGN_OR_RETURN(ExrImage f, ReadExr(fit, {"fitted"}));
    m.fitted = Image<uint8_t>(f.pixels.width(), f.pixels.height(), 1, uint8_t(0));
    for (size_t k = 0; k < m.fitted.size(); ++k)
      m.fitted.values()[k] = f.pixels.values()[k] > 0.5f ? 255 : 0;
  } else {
    m.fitted = Image<uint8_t>(m.rho_d.width(), m.rho_d.height(), 1, uint8_t(255));
  }
  if (const auto normals = directory / D::kNormals; std::filesystem::exists(normals, ec)) {
    TOILE_ASSIGN_OR_RETURN(ExrImage n, ReadExr(normals, {"nx", "ny", "nz"}));
    m.normal = std::move(n.pixels);
  }
  return m;
}

nlohmann::json HeldOutLight::ToJson() const {
  return {{"light", light},
          {"elevation_deg", elevation_deg},
          {"azimuth_deg", azimuth_deg},
          {"psnr_db", psnr_db},
          {"samples", samples}};
}

Status WriteReflectance(const std::filesystem::path& directory, const ReflectanceResult& result,
                        const ReflectanceOptions& options) {
  TOILE_RETURN_IF_ERROR(WriteReflectanceMaps(directory, result.maps));
  const ReflectanceReport& r = result.report;
  nlohmann::json samples = nlohmann::json::object();
  for (size_t s = 0; s < size_t(SampleStatus::kCount); ++s)
    samples[std::string(EnumToString(SampleStatus(s)))] = r.samples[s];
  nlohmann::json by_light = nlohmann::json::array();
  for (const HeldOutLight& l : r.holdout_lights) by_light.push_back(l.ToJson());
  nlohmann::json doc = {
      {"kind", "toile-reflectance"},
      {"version", 1},
      {"model", "f = rho_d + rho_s (Cx vx lx + Cy vy ly + Cz vz lz)^k, tangent frame, Cz = 1"},
      {"views", r.views},
      {"lights", r.lights},
      {"held_out_lights", r.held_out_lights},
      {"texels", r.texels},
      {"fitted", r.fitted},
      {"too_few_samples", r.too_few},
      {"fitted_with_second_class_samples", r.fitted_second_class},
      {"photometric_normals", r.photometric_normals},
      {"samples", samples},
      {"ambient_frames", r.ambient_frames},
      {"holdout_psnr_db", r.holdout_psnr_db},
      {"holdout_psnr_shadowed_texels_db", r.holdout_psnr_shadowed_texels_db},
      {"holdout_lights", by_light},
      {"rms_median", r.rms_median},
      {"options", ToJson(options)},
  };
  return WriteFileAtomic(directory / D::kReport, doc.dump(2) + "\n");
}

Status WriteReflectanceFigures(const std::filesystem::path& directory, const ReflectanceMaps& m,
                               MapRows rows) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  constexpr double kPi = 3.14159265358979323846;
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "rho_d.png", SrgbPicture(m.rho_d, kPi, rows).view()));
  TOILE_RETURN_IF_ERROR(
      WriteImage(directory / "rho_s.png", SrgbPicture(m.rho_s, 0.5, rows).view()));
  TOILE_RETURN_IF_ERROR(WriteImage(
      directory / "k.png",
      WithColourBar(
          TurboPicture(m.lobe, 3, m.fitted, rows,
                       [](float k) { return std::log(std::max(k, 1.f)) / std::log(500.f); }),
          "the lobe's exponent k (log scale); black: not fitted", "1", "500")
          .view()));
  float worst = 1e-6f;
  for (float v : m.residual.values())
    if (std::isfinite(v)) worst = std::max(worst, v);
  TOILE_RETURN_IF_ERROR(WriteImage(
      directory / "residual.png",
      WithColourBar(TurboPicture(m.residual, 0, m.fitted, rows, [&](float v) { return v / worst; }),
                    "the fit's RMS residual (1/sr)", "0", fmt::format("{:.4f}", worst))
          .view()));
  float most = 1;
  for (float v : m.samples.values()) most = std::max(most, v);
  TOILE_RETURN_IF_ERROR(WriteImage(
      directory / "samples.png",
      WithColourBar(TurboPicture(m.samples, 0, m.fitted, rows, [&](float v) { return v / most; }),
                    "samples fitted per texel", "0", fmt::format("{:.0f}", most))
          .view()));
  bool held_out = false;
  for (float v : m.holdout_rms.values()) held_out |= std::isfinite(v);
  if (held_out) {
    TOILE_RETURN_IF_ERROR(WriteImage(
        directory / "holdout.png",
        WithColourBar(
            TurboPicture(m.holdout_rms, 0, m.fitted, rows, [](float v) { return v / 0.1f; }),
            "RMS error on the held-out lights (image values)", "0", "0.1 or more")
            .view()));
  }
  return Ok();
}

}  // namespace toile::processing
