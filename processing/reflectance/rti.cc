#include "toile/processing/reflectance/rti.h"

#include <tbb/parallel_for.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>

#include "scan_frames.h"
#include "toile/core/config.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/lafortune.h"
#include "toile/core/validate.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/reflectance/rti_bases.h"

namespace toile::processing {
namespace {

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

std::optional<double> Number(const std::string& text) {
  double v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size()) return std::nullopt;
  return v;
}

// An image named in a .lp: as written (relative to the .lp's folder), else by its file name
// beside the .lp (RTIBuilder writes absolute Windows paths).
std::optional<std::filesystem::path> FindImage(const std::filesystem::path& lp,
                                               const std::string& name) {
  const std::filesystem::path dir = lp.parent_path();
  std::filesystem::path p(name);
  if (p.is_relative()) p = dir / p;
  std::error_code ec;
  if (std::filesystem::is_regular_file(p, ec)) return p;
  const auto slash = name.find_last_of("/\\");
  const std::filesystem::path beside =
      dir / name.substr(slash == std::string::npos ? 0 : slash + 1);
  if (std::filesystem::is_regular_file(beside, ec)) return beside;
  return std::nullopt;
}

}  // namespace

Result<LightFile> ReadLightFile(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(std::string text, ReadFileText(path));
  const std::string where = path.string();
  std::vector<std::pair<int, std::string>> lines;  // (line number, text), blank lines skipped
  {
    std::istringstream in(text);
    int number = 0;
    for (std::string line; std::getline(in, line);) {
      ++number;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.find_first_not_of(" \t") != std::string::npos) lines.emplace_back(number, line);
    }
  }
  if (lines.empty())
    return MakeError(ErrorCode::kCorrupt, "{}: empty: not a .lp light file", where);
  const auto count_tokens = Tokens(lines[0].second);
  const auto count = count_tokens.size() == 1 ? Number(count_tokens[0]) : std::nullopt;
  if (!count || *count != std::floor(*count) || *count < 1 || *count > 100000) {
    return MakeError(ErrorCode::kCorrupt,
                     "{}:{}: '{}' is not an image count (a .lp starts with the number of images)",
                     where, lines[0].first, lines[0].second);
  }
  if (size_t(*count) != lines.size() - 1) {
    return MakeError(ErrorCode::kCorrupt, "{}:{}: the count says {} images, the file lists {}",
                     where, lines[0].first, size_t(*count), lines.size() - 1);
  }
  LightFile out;
  out.path = path;
  for (size_t k = 1; k < lines.size(); ++k) {
    const auto& [number, line] = lines[k];
    const auto t = Tokens(line);
    if (t.size() < 4) {
      return MakeError(ErrorCode::kCorrupt, "{}:{}: '{}' is not '<image> <x> <y> <z>'", where,
                       number, line);
    }
    Eigen::Vector3d d;
    for (int c = 0; c < 3; ++c) {
      const auto v = Number(t[t.size() - 3 + size_t(c)]);
      if (!v || !std::isfinite(*v)) {
        return MakeError(ErrorCode::kCorrupt,
                         "{}:{}: the light direction '{} {} {}' is not three numbers", where,
                         number, t[t.size() - 3], t[t.size() - 2], t[t.size() - 1]);
      }
      d[c] = *v;
    }
    // stableNorm: a component of 1e200 is a direction too, and its square overflows.
    if (d.stableNorm() < 1e-4) {
      return MakeError(ErrorCode::kCorrupt, "{}:{}: the light direction is zero", where, number);
    }
    std::string name = t[0];
    for (size_t i = 1; i + 3 < t.size(); ++i) name += " " + t[i];
    const auto image = FindImage(path, name);
    if (!image) {
      return MakeError(ErrorCode::kNotFound, "{}:{}: image '{}' not found (nor beside the .lp)",
                       where, number, name);
    }
    out.images.push_back(*image);
    out.directions.push_back(d.stableNormalized());
  }
  return out;
}

Status WriteLightFile(const std::filesystem::path& path, const LightFile& lights) {
  std::string text = fmt::format("{}\n", lights.images.size());
  for (size_t k = 0; k < lights.images.size(); ++k) {
    const auto& d = lights.directions[k];
    text += fmt::format("{} {:.8f} {:.8f} {:.8f}\n", lights.images[k].filename().string(), d.x(),
                        d.y(), d.z());
  }
  return WriteFileAtomic(path, text);
}

Status RtiOptions::Validate() const {
  return Check()
      .InRange("holdout", holdout, 0, 1000)
      .InRange("shadow_fraction", shadow_fraction, 0.0, 0.8)
      .InRange("highlight_fraction", highlight_fraction, 0.0, 0.5)
      .InRange("min_cos", min_cos, 0.0, 0.99)
      .Nested("fit", fit.Validate())
      .Done();
}

Result<RtiResult> FitRti(const LightFile& lights, const RtiOptions& options,
                         const std::function<void(int, int)>& progress) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const int n = int(lights.images.size());
  if (n < 6) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {} lights: a fit needs 6 at least",
                     lights.path.string(), n);
  }
  RtiResult r;
  r.lights = n;
  std::vector<bool> held(size_t(n), false);
  for (int k = 0; k < n; ++k) {
    held[size_t(k)] = options.holdout > 0 && k % options.holdout == options.holdout - 1;
    r.held_out += held[size_t(k)];
  }
  // The images, as values in [0, 1] (RGB).
  std::vector<Image<float>> images;
  int w = 0, h = 0;
  for (int k = 0; k < n; ++k) {
    const auto& file = lights.images[size_t(k)];
    TOILE_ASSIGN_OR_RETURN(AnyImage any, ReadImage(file));
    if (k == 0) {
      w = WidthOf(any);
      h = HeightOf(any);
      r.srgb = DepthOf(any) == PixelDepth::kU8;
    } else if (WidthOf(any) != w || HeightOf(any) != h) {
      return MakeError(ErrorCode::kInvalidArgument, "{}: {}x{}, the first image is {}x{}",
                       file.string(), WidthOf(any), HeightOf(any), w, h);
    }
    const double full = DepthOf(any) == PixelDepth::kU8    ? 255
                        : DepthOf(any) == PixelDepth::kU16 ? 65535
                                                           : 1;
    const Image<float> f = FloatOf(any);
    Image<float> rgb(w, h, 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c)  // grey images give all three
          rgb(x, y, c) = float(f(x, y, f.channels() >= 3 ? c : 0) / full);
    images.push_back(std::move(rgb));
    if (progress) progress(k + 1, n + h);
  }
  std::vector<int> fit_lights;
  for (int k = 0; k < n; ++k)
    if (!held[size_t(k)]) fit_lights.push_back(k);
  // PTM: one least-squares matrix for every pixel (the lights are the same).
  Eigen::MatrixXd a(fit_lights.size(), 6);
  for (size_t i = 0; i < fit_lights.size(); ++i) {
    a.row(Eigen::Index(i)) = PtmTerms(lights.directions[size_t(fit_lights[i])]).transpose();
  }
  const Eigen::MatrixXd ptm_solve = (a.transpose() * a).ldlt().solve(a.transpose());
  // The RTI community's bases, each an operator from the fitted lights' values to the held-out's.
  std::vector<Eigen::Vector3d> fitted_directions, held_directions;
  std::vector<int> held_lights;
  for (int k = 0; k < n; ++k) {
    (held[size_t(k)] ? held_directions : fitted_directions).push_back(lights.directions[size_t(k)]);
    if (held[size_t(k)]) held_lights.push_back(k);
  }
  const std::vector<RtiBasis> bases =
      held_lights.empty() ? std::vector<RtiBasis>{} : RtiBases(fitted_directions, held_directions);
  // The operators stacked (basis after basis), so that a pixel's colour takes one product.
  const Eigen::Index held_count = Eigen::Index(held_lights.size());
  Eigen::MatrixXd predict_held(held_count * Eigen::Index(bases.size()),
                               Eigen::Index(fit_lights.size()));
  for (size_t q = 0; q < bases.size(); ++q)
    predict_held.middleRows(Eigen::Index(q) * held_count, held_count) = bases[q].predict;
  std::vector<std::vector<double>> sse_bases(bases.size(), std::vector<double>(size_t(h), 0));

  r.maps.normal = Image<float>(w, h, 3, 0.f);
  r.ptm = Image<float>(w, h, 18, 0.f);
  r.maps = ReflectanceMaps::Empty(w, h);
  ReflectanceMaps& m = r.maps;
  std::vector<double> sse_lafortune(size_t(h), 0);
  std::vector<size_t> count(size_t(h), 0);
  const auto linear = [&](double v) { return r.srgb ? SrgbDecode(v) : v; };
  const auto encode = [&](double v) { return r.srgb ? SrgbEncode(v) : std::clamp(v, 0.0, 1.0); };
  std::atomic<int> rows_done = 0;
  tbb::parallel_for(0, h, [&](int y) {
    if (const int rows = rows_done++; progress && rows % 8 == 0) progress(n + rows, n + h);
    std::vector<float> px, py, pz, value[3], vx, vy, vz;
    std::vector<double> lum(static_cast<size_t>(n));
    std::vector<int> order;
    for (int x = 0; x < w; ++x) {
      // PTM per colour, on the values as stored; every basis on the held-out lights.
      for (int c = 0; c < 3; ++c) {
        Eigen::VectorXd b(fit_lights.size());
        for (size_t i = 0; i < fit_lights.size(); ++i)
          b(Eigen::Index(i)) = images[size_t(fit_lights[i])](x, y, c);
        const Eigen::VectorXd coefficients = ptm_solve * b;
        for (int j = 0; j < 6; ++j) r.ptm(x, y, 6 * c + j) = float(coefficients(j));
        const Eigen::VectorXd predicted = predict_held * b;
        for (size_t q = 0; q < bases.size(); ++q)
          for (Eigen::Index i = 0; i < held_count; ++i)
            sse_bases[q][size_t(y)] +=
                std::pow(std::clamp(predicted(Eigen::Index(q) * held_count + i), 0.0, 1.0) -
                             images[size_t(held_lights[size_t(i)])](x, y, c),
                         2);
      }
      // Photometric stereo on the linear luminance, shadows and highlights left out.
      order.clear();
      for (int k : fit_lights) {
        const auto& im = images[size_t(k)];
        lum[size_t(k)] = (linear(im(x, y, 0)) + linear(im(x, y, 1)) + linear(im(x, y, 2))) / 3;
        if (lights.directions[size_t(k)].z() > options.min_cos) order.push_back(k);
      }
      std::sort(order.begin(), order.end(),
                [&](int p, int q) { return lum[size_t(p)] < lum[size_t(q)]; });
      // Shadows: black beside the pixel's bright lights (cast shadows are), then the darkest
      // fraction of the rest (attached shadows, penumbrae).
      size_t black = 0;
      if (!order.empty()) {
        const double bright = lum[size_t(order[order.size() * 9 / 10])];
        while (black < order.size() && lum[size_t(order[black])] < 0.05 * bright) ++black;
      }
      const size_t low = black + size_t(options.shadow_fraction * double(order.size() - black));
      const size_t high = order.size() - size_t(options.highlight_fraction * double(order.size()));
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      if (high > low + 4) {
        std::vector<double> weight(size_t(n), 1.0);
        for (int round = 0; round < 5; ++round) {
          Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
          Eigen::Vector3d atb = Eigen::Vector3d::Zero();
          for (size_t i = low; i < high; ++i) {
            const int k = order[i];
            const Eigen::Vector3d& l = lights.directions[size_t(k)];
            ata += weight[size_t(k)] * l * l.transpose();
            atb += weight[size_t(k)] * lum[size_t(k)] * l;
          }
          g = ata.ldlt().solve(atb);
          std::vector<double> residuals;
          for (size_t i = low; i < high; ++i)
            residuals.push_back(
                std::abs(lum[size_t(order[i])] - g.dot(lights.directions[size_t(order[i])])));
          std::nth_element(residuals.begin(), residuals.begin() + residuals.size() / 2,
                           residuals.end());
          const double delta = std::max(1.345 * 1.4826 * residuals[residuals.size() / 2], 1e-6);
          for (size_t i = low; i < high; ++i) {
            const int k = order[i];
            const double res = std::abs(lum[size_t(k)] - g.dot(lights.directions[size_t(k)]));
            weight[size_t(k)] = res <= delta ? 1 : delta / res;
          }
        }
      }
      Eigen::Vector3d normal =
          g.z() > 0 && g.norm() > 0 ? g.normalized() : Eigen::Vector3d::UnitZ();
      for (int c = 0; c < 3; ++c) r.maps.normal(x, y, c) = float(normal[c]);
      // Lafortune in the local frame: view along the image's z, lights directional.
      const Eigen::Matrix3d tangent = TangentFrame(normal);
      const Eigen::Vector3d v = tangent * Eigen::Vector3d::UnitZ();
      px.clear();
      py.clear();
      pz.clear();
      for (auto& vv : value) vv.clear();
      for (int k : fit_lights) {
        const Eigen::Vector3d l = tangent * lights.directions[size_t(k)];
        if (l.z() < options.min_cos) continue;
        // A shadow: among the darkest, and under half what the diffuse normal predicts.
        const double diffuse = g.dot(lights.directions[size_t(k)]);
        if (lum[size_t(k)] < 0.5 * diffuse &&
            lum[size_t(k)] <= lum[size_t(order[std::min(low, order.size() - 1)])])
          continue;
        px.push_back(float(v.x() * l.x()));
        py.push_back(float(v.y() * l.y()));
        pz.push_back(float(v.z() * l.z()));
        for (int c = 0; c < 3; ++c)
          value[c].push_back(float(linear(images[size_t(k)](x, y, c)) / l.z()));
      }
      // One view for every sample: the peak bound needs it.
      vx.assign(px.size(), float(v.x()));
      vy.assign(px.size(), float(v.y()));
      vz.assign(px.size(), float(v.z()));
      const LafortuneFit fit = FitLafortune(
          {int(px.size()), px, py, pz, {value[0], value[1], value[2]}, vx, vy, vz}, options.fit);
      if (fit.fitted) {
        for (int c = 0; c < 3; ++c) {
          m.rho_d(x, y, c) = float(fit.material.rho_d[c]);
          m.rho_s(x, y, c) = float(fit.material.rho_s[c]);
        }
        m.lobe(x, y, 0) = float(fit.material.lobe.cx);
        m.lobe(x, y, 1) = float(fit.material.lobe.cy);
        m.lobe(x, y, 2) = float(fit.material.lobe.cz);
        m.lobe(x, y, 3) = float(fit.material.lobe.k);
        m.residual(x, y) = float(fit.rms);
        m.samples(x, y) = float(fit.samples);
        m.fitted(x, y) = 255;
      }
      // Both models on the held-out lights. The Lafortune model knows no shadow: the pixel's
      // visibility towards a held-out light is that of its nearest fitted lights (inverse
      // angular distance), black ones shadowed.
      std::vector<uint8_t> lit(static_cast<size_t>(n), 1);
      double pixel_sse = 0;
      int pixel_count = 0;
      for (size_t i = 0; i < black; ++i) lit[size_t(order[i])] = 0;
      for (int k = 0; k < n; ++k) {
        if (!held[size_t(k)]) continue;
        const Eigen::Vector3d& d = lights.directions[size_t(k)];
        std::array<std::pair<double, int>, 4> nearest;
        nearest.fill({1e9, -1});
        for (int q : fit_lights) {
          const double angle =
              std::acos(std::clamp(d.dot(lights.directions[size_t(q)]), -1.0, 1.0));
          if (angle < nearest.back().first) {
            nearest.back() = {angle, q};
            std::sort(nearest.begin(), nearest.end());
          }
        }
        double visible = 0, weights = 0;
        for (const auto& [angle, q] : nearest) {
          if (q < 0) continue;
          const double weight = 1 / std::max(angle, 1e-3);
          visible += weight * lit[size_t(q)];
          weights += weight;
        }
        visible = weights > 0 ? visible / weights : 1;
        const Eigen::Vector3d l = tangent * d;
        const double vv[3] = {v.x(), v.y(), v.z()}, ll[3] = {l.x(), l.y(), l.z()};
        const auto f = LafortuneBrdfRgb(fit.material, vv, ll);
        for (int c = 0; c < 3; ++c) {
          const double captured = images[size_t(k)](x, y, c);
          const double lafortune =
              fit.fitted ? encode(l.z() > 0 ? visible * f[c] * l.z() : 0.0) : 0.0;
          sse_lafortune[size_t(y)] += std::pow(lafortune - captured, 2);
          pixel_sse += std::pow(lafortune - captured, 2);
          ++pixel_count;
          ++count[size_t(y)];
        }
      }
      if (pixel_count > 0) m.holdout_rms(x, y) = float(std::sqrt(pixel_sse / pixel_count));
    }
  });
  const double total = double(std::accumulate(count.begin(), count.end(), size_t(0)));
  auto psnr = [&](const std::vector<double>& sse) {
    const double s = std::accumulate(sse.begin(), sse.end(), 0.0);
    return total > 0 && s > 0 ? 10 * std::log10(total / s) : 0.0;
  };
  r.lafortune_psnr_db = psnr(sse_lafortune);
  for (size_t q = 0; q < bases.size(); ++q) {
    const RtiBaseline scored{bases[q].name, bases[q].variant, bases[q].coefficients,
                             psnr(sse_bases[q])};
    auto same = std::find_if(r.baselines.begin(), r.baselines.end(),
                             [&](const RtiBaseline& b) { return b.name == scored.name; });
    if (same == r.baselines.end())
      r.baselines.push_back(scored);
    else if (scored.psnr_db > same->psnr_db)
      *same = scored;  // RBF: its best width
  }
  for (const RtiBaseline& b : r.baselines)
    if (b.name == "PTM") r.ptm_psnr_db = b.psnr_db;
  return r;
}

namespace {

nlohmann::json BaselinesJson(const std::vector<RtiBaseline>& baselines) {
  nlohmann::json out = nlohmann::json::array();
  for (const RtiBaseline& b : baselines)
    out.push_back({{"name", b.name},
                   {"variant", b.variant},
                   {"coefficients", b.coefficients},
                   {"psnr_db", b.psnr_db}});
  return out;
}

}  // namespace

Status WriteRti(const std::filesystem::path& directory, const RtiResult& result,
                const RtiOptions& options) {
  TOILE_RETURN_IF_ERROR(WriteReflectanceMaps(directory, result.maps));  // normals.exr too
  Image<uint8_t> picture(result.maps.normal.width(), result.maps.normal.height(), 3);
  for (int y = 0; y < picture.height(); ++y)
    for (int x = 0; x < picture.width(); ++x)
      for (int c = 0; c < 3; ++c)  // the OpenGL convention: x red, y green, z blue
        picture(x, y, c) = uint8_t(std::lround(127.5 * (1 + result.maps.normal(x, y, c))));
  TOILE_RETURN_IF_ERROR(WriteImage(directory / "normals.png", picture.view()));
  std::vector<std::string> names;
  for (const char* colour : {"R", "G", "B"})
    for (int j = 0; j < 6; ++j) names.push_back(fmt::format("{}.a{}", colour, j));
  std::vector<ExrPlane> planes;
  for (int p = 0; p < 18; ++p) planes.push_back({names[size_t(p)], result.ptm.view(), p});
  TOILE_RETURN_IF_ERROR(WriteExrPlanes(directory / "ptm.exr", planes));
  nlohmann::json doc = {{"kind", "toile-rti-fit"},
                        {"version", 1},
                        {"lights", result.lights},
                        {"held_out", result.held_out},
                        {"srgb", result.srgb},
                        {"lafortune_psnr_db", result.lafortune_psnr_db},
                        {"ptm_psnr_db", result.ptm_psnr_db},
                        {"ptm", "per colour a0 lu^2 + a1 lv^2 + a2 lu lv + a3 lu + a4 lv + a5"},
                        {"baselines", BaselinesJson(result.baselines)},
                        {"options", ToJson(options)}};
  return WriteFileAtomic(directory / "rti.json", doc.dump(2) + "\n");
}

Result<LightFile> ExportRti(const Recording& rec, const Heightfield& hf,
                            const RigCalibration& calibration,
                            const std::filesystem::path& directory,
                            const std::function<void(int, int)>& progress) {
  if (!calibration.radiometry) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the calibration has no radiometry (the camera's response): run `toile "
                     "calibrate radiometry` first");
  }
  const RadiometricCalibration& radiometry = *calibration.radiometry;
  TOILE_ASSIGN_OR_RETURN(ScanLights scan, ReadScanLights(rec, calibration));
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  const PinholeIntrinsics& camera = calibration.camera;
  const int w = camera.width, h = camera.height;
  std::map<int, ScanFrame> ambient;
  for (const auto& [index, e] : scan.ambient) {
    TOILE_ASSIGN_OR_RETURN(ScanFrame f, LoadScanFrame(rec, *e, camera));
    ambient.emplace(index, std::move(f));
  }
  const float saturation = float(0.92 * radiometry.full_scale_dn);
  const LinearResponse linear(radiometry);
  auto load = [&](const ScanLight& light) -> Result<std::vector<ScanFrame>> {
    std::vector<ScanFrame> frames;
    for (const ScanExposure& x : light.exposures) {
      TOILE_ASSIGN_OR_RETURN(ScanFrame f, LoadScanFrame(rec, *x.event, camera));
      frames.push_back(std::move(f));
    }
    return frames;
  };
  // Saturated everywhere: as bright as the shortest exposure's full scale.
  auto radiance = [&](const ScanLight& light, const std::vector<ScanFrame>& frames, int x, int y,
                      int c) {
    const MergedColour m = MergeColour(light, frames, ambient, linear, saturation, 0, c, x, y);
    return m.saturated ? float(radiometry.full_scale_dn / light.exposures.back().exposure_us)
                       : std::max(0.f, m.radiance);
  };
  // One scale for every image: the 99.5th percentile of all of them (every 97th value) at 0.9.
  const int total = int(scan.lights.size()) * 2;
  int done = 0;
  std::vector<float> sample;
  const size_t values = size_t(w) * h * 3;
  for (const ScanLight& light : scan.lights) {
    TOILE_ASSIGN_OR_RETURN(std::vector<ScanFrame> frames, load(light));
    for (size_t i = 0; i < values; i += 97)
      sample.push_back(radiance(light, frames, int(i / 3 % w), int(i / 3 / w), int(i % 3)));
    if (progress) progress(++done, total);
  }
  std::nth_element(sample.begin(), sample.begin() + sample.size() * 995 / 1000, sample.end());
  const double scale = 0.9 / std::max(1e-12f, sample[sample.size() * 995 / 1000]);
  // Directions from the canvas's centre, in the canvas frame (x right, y up the image).
  const Eigen::Vector2d centre =
      hf.TexelToCanvas(0.5 * (hf.width() - 1), 0.5 * (hf.height_texels() - 1));
  LightFile out;
  out.path = directory / "lights.lp";
  for (const ScanLight& light : scan.lights) {
    TOILE_ASSIGN_OR_RETURN(std::vector<ScanFrame> frames, load(light));
    Image<uint8_t> picture(w, h, 3);
    tbb::parallel_for(0, h, [&](int y) {
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c)
          picture(x, y, c) =
              uint8_t(std::lround(255 * SrgbEncode(radiance(light, frames, x, y, c) * scale)));
    });
    const auto file = directory / fmt::format("light_{:03d}.png", light.light_index);
    TOILE_RETURN_IF_ERROR(WriteImage(file, picture.view()));
    const Eigen::Vector3d lamp = (hf.canvas_from_camera * light.lamp).xyz;
    out.images.push_back(file);
    out.directions.push_back((lamp - Eigen::Vector3d(centre.x(), centre.y(), 0)).normalized());
    if (progress) progress(++done, total);
  }
  TOILE_RETURN_IF_ERROR(WriteLightFile(out.path, out));
  return out;
}

}  // namespace toile::processing
