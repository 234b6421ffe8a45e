#include "toile/calibration/radiometry.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <random>

#include "figure.h"
#include "toile/core/files.h"
#include "toile/core/log.h"
#include "toile/processing/colour_map.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::calibration {
namespace {

struct Plane {
  Eigen::Vector3d normal;  // towards the camera
  double offset = 0;       // normal . p + offset = 0
  double Distance(const Eigen::Vector3d& p) const { return normal.dot(p) + offset; }
};

Plane FitPlane(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= double(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Plane plane;
  plane.normal = eig.eigenvectors().col(0);
  if (plane.normal.dot(-mean) < 0) plane.normal = -plane.normal;
  plane.offset = -plane.normal.dot(mean);
  return plane;
}

// The plane of most of `central` (the decoded points around the image's centre: RANSAC on three
// points, then least squares on the inliers among `points`): the white target, not the wall
// around it.
std::optional<Plane> TargetPlane(const std::vector<Eigen::Vector3d>& central,
                                 const std::vector<Eigen::Vector3d>& points, double tolerance) {
  if (central.size() < 100) return std::nullopt;
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> pick(0, central.size() - 1);
  size_t best = 0;
  Plane best_plane;
  for (int iteration = 0; iteration < 300; ++iteration) {
    const Eigen::Vector3d& a = central[pick(rng)];
    const Eigen::Vector3d& b = central[pick(rng)];
    const Eigen::Vector3d& c = central[pick(rng)];
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    Plane p{n.normalized(), 0};
    p.offset = -p.normal.dot(a);
    size_t inliers = 0;
    for (size_t i = 0; i < central.size(); i += 3)
      if (std::abs(p.Distance(central[i])) < tolerance) ++inliers;
    if (inliers > best) {
      best = inliers;
      best_plane = p;
    }
  }
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Eigen::Vector3d> inliers;
    for (const auto& q : points)
      if (std::abs(best_plane.Distance(q)) < tolerance) inliers.push_back(q);
    if (inliers.size() < 100) return std::nullopt;
    best_plane = FitPlane(inliers);
  }
  return best_plane;
}

// A block of the target (its pixels of one colour, averaged: the fits work on logarithms, which
// single noisy pixels would bias).
struct Sample {
  int x, y;               // the block's first pixel
  int channel, colour;    // read from `channel`; 0 R, 1 G, 2 B (or 0 for grey)
  Eigen::Vector3d point;  // the block's centre on the target, camera frame (mm)
};

// The mean of a sample's pixels of its colour in `frame`.
float ValueOf(const Image<float>& frame, const Sample& s, int block, ColourLayout colours) {
  float sum = 0;
  int n = 0;
  for (int y = s.y; y < s.y + block; ++y)
    for (int x = s.x; x < s.x + block; ++x) {
      if (colours == ColourLayout::kMosaic && (x & 1) + (y & 1) != s.colour) continue;
      sum += frame(x, y, s.channel);
      ++n;
    }
  return sum / float(n);
}

// The radiometry stream's frames, by kind.
struct RadiometryFrames {
  const EventDoc *dark = nullptr, *ambient = nullptr;
  std::vector<const EventDoc*> series, lamps, settings;
  int count() const { return 2 + int(series.size() + lamps.size() + settings.size()); }
};

Result<RadiometryFrames> FindFrames(const Recording& rec, const std::string& where) {
  RadiometryFrames f;
  for (const auto& e : rec.events) {
    if (e.stream != "radiometry") continue;
    const std::string kind = e.data.value("kind", "");
    if (kind == "dark") f.dark = &e;
    if (kind == "ambient") f.ambient = &e;
    if (kind == "series") f.series.push_back(&e);
    if (kind == "lamp") f.lamps.push_back(&e);
    if (kind == "setting") f.settings.push_back(&e);
  }
  if (!f.dark || !f.ambient || f.series.size() < 3 || f.lamps.size() < 3) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: the radiometry stream needs a dark and an ambient frame, an exposure "
                     "series of three frames and three lamp positions at least (has {}, {}, {}, "
                     "{}): capture it again",
                     where, f.dark ? 1 : 0, f.ambient ? 1 : 0, f.series.size(), f.lamps.size());
  }
  return f;
}

// Reads the stream's frames as floats at the camera's size, counting them for the progress; the
// frames tell the colour layout and the full scale.
class FrameReader {
 public:
  FrameReader(const Recording& rec, const PinholeIntrinsics& camera, const std::string& where,
              int total, const std::function<void(int, int)>& progress)
      : rec_(rec), camera_(camera), where_(where), total_(total), progress_(progress) {}

  Result<Image<float>> Load(const EventDoc& e) {
    TOILE_ASSIGN_OR_RETURN(AnyImage image, rec_.LoadFrame(e));
    if (WidthOf(image) != camera_.width || HeightOf(image) != camera_.height) {
      return MakeError(ErrorCode::kInvalidArgument, "{}: frame '{}' is {}x{}, the camera {}x{}",
                       where_, e.frame, WidthOf(image), HeightOf(image), camera_.width,
                       camera_.height);
    }
    colours_ = ColourLayoutOf(image, e.data.value("pixel_format", ""));
    full_scale_dn_ =
        double((1 << e.data.value("bit_depth", DepthOf(image) == PixelDepth::kU8 ? 8 : 16)) - 1);
    if (progress_) progress_(++done_, total_);
    return FloatOf(image);
  }
  // The frame read as its samples' values.
  Result<std::vector<float>> Values(const EventDoc& e, const std::vector<Sample>& samples,
                                    int block) {
    TOILE_ASSIGN_OR_RETURN(Image<float> frame, Load(e));
    std::vector<float> values;
    values.reserve(samples.size());
    for (const Sample& smp : samples) values.push_back(ValueOf(frame, smp, block, colours_));
    return values;
  }
  ColourLayout colours() const { return colours_; }
  double full_scale_dn() const { return full_scale_dn_; }

 private:
  const Recording& rec_;
  const PinholeIntrinsics& camera_;
  const std::string& where_;
  int total_, done_ = 0;
  const std::function<void(int, int)>& progress_;
  ColourLayout colours_ = ColourLayout::kGrey;
  double full_scale_dn_ = 0;
};

// The white target: its plane from the codes, and its samples, the blocks wholly on the plane
// away from its edge (`mask`: their pixels).
struct Target {
  Plane plane;
  std::vector<Sample> samples;
  Image<uint8_t> mask;
};

Result<Target> FindTarget(const Recording& rec, const RigCalibration& calibration,
                          const RadiometryOptions& options, ColourLayout colours,
                          const std::string& where) {
  auto decoded = processing::DecodeStructuredLightStream(
      rec, "radiometry", [](const EventDoc& e) { return e.data.value("kind", "") == "pattern"; },
      options.decode);
  if (!decoded) return std::unexpected(decoded.error().WithContext("the white target's codes"));
  TOILE_ASSIGN_OR_RETURN(
      processing::Map3D map,
      processing::Triangulate(decoded->merged, calibration, options.triangulation));
  std::vector<Eigen::Vector3d> points, central;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      if (!map.valid(x, y)) continue;
      points.emplace_back(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      if (std::abs(x - map.width() / 2) < map.width() / 6 &&
          std::abs(y - map.height() / 2) < map.height() / 6)
        central.push_back(points.back());
    }
  const auto plane = TargetPlane(central, points, options.max_plane_residual_mm);
  if (!plane) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no plane among the decoded points around the image's centre: is the "
                     "white target across the centre of the camera's field, and in the "
                     "projector's? Capture it again",
                     where);
  }
  cv::Mat on_plane(map.height(), map.width(), CV_8U, cv::Scalar(0));
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      const Eigen::Vector3d p(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      if (map.valid(x, y) && std::abs(plane->Distance(p)) < options.max_plane_residual_mm)
        on_plane.at<uint8_t>(y, x) = 255;
    }
  const int m = options.target_margin_px;
  cv::morphologyEx(on_plane, on_plane, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
  if (m > 0)
    cv::erode(on_plane, on_plane,
              cv::getStructuringElement(cv::MORPH_RECT, {2 * m + 1, 2 * m + 1}));
  Target target{*plane, {}, Image<uint8_t>(map.width(), map.height(), 1, uint8_t(0))};
  const PinholeCamera<frame::Camera> camera(calibration.camera);
  const int block = options.sample_block_px;
  for (int y0 = 0; y0 + block <= map.height(); y0 += block)
    for (int x0 = 0; x0 + block <= map.width(); x0 += block) {
      bool inside = true;
      for (int y = y0; y < y0 + block && inside; ++y)
        for (int x = x0; x < x0 + block && inside; ++x) inside = on_plane.at<uint8_t>(y, x) != 0;
      if (!inside) continue;
      const double centre = 0.5 * (block - 1);
      const auto ray = camera.RayThroughPixel({x0 + centre, y0 + centre});
      if (!ray) continue;
      const Eigen::Vector3d u = ray->direction.xyz;
      const Eigen::Vector3d point = (-plane->offset / plane->normal.dot(u)) * u;
      if (colours == ColourLayout::kGrey) {
        target.samples.push_back({x0, y0, 0, 0, point});
      } else {
        for (int c = 0; c < 3; ++c)
          target.samples.push_back({x0, y0, colours == ColourLayout::kRgb ? c : 0, c, point});
      }
      for (int y = y0; y < y0 + block; ++y)
        for (int x = x0; x < x0 + block; ++x) target.mask(x, y, 0) = 255;
    }
  if (target.samples.size() < 200) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: only {} samples on the white target (200 needed): make it fill more of "
                     "the image and capture again",
                     where, target.samples.size());
  }
  return target;
}

// The response from the exposure series under one lamp position (`frames[j][sample]` at
// `exposures[j]`): for a dark level, the gamma that makes log(n) proportional to log(t) per
// sample; the dark level that fits best, searched below the dark frame's (a gamma camera's
// encoding lifts the faintest stray light well above it). Sets r's dark level, gamma and
// response RMS.
Status FitResponse(const std::vector<std::vector<float>>& frames,
                   const std::vector<double>& exposures, size_t samples,
                   const RadiometryOptions& options, RadiometricCalibration& r,
                   const std::string& where) {
  struct Fit {
    double gamma = 1, rms = std::numeric_limits<double>::infinity();
    size_t samples = 0;
  };
  auto fit = [&](double dark_dn) {
    const double span = r.full_scale_dn - dark_dn;
    double sxy = 0, sxx = 0, syy = 0;
    size_t count = 0, used = 0;
    for (size_t sample = 0; sample < samples; ++sample) {
      double xs[16], ys[16];
      int k = 0;
      for (size_t j = 0; j < frames.size() && k < 16; ++j) {
        const double n = (frames[j][sample] - dark_dn) / span;
        if (n < options.min_signal_fraction || n > options.max_signal_fraction) continue;
        xs[k] = std::log(n);
        ys[k++] = std::log(exposures[j]);
      }
      if (k < 3) continue;
      double mx = 0, my = 0;
      for (int i = 0; i < k; ++i) {
        mx += xs[i];
        my += ys[i];
      }
      mx /= k;
      my /= k;
      for (int i = 0; i < k; ++i) {
        sxy += (xs[i] - mx) * (ys[i] - my);
        sxx += (xs[i] - mx) * (xs[i] - mx);
        syy += (ys[i] - my) * (ys[i] - my);
      }
      count += size_t(k);
      ++used;
    }
    Fit f;
    if (used < 100 || sxx <= 0) return f;
    f.gamma = sxy / sxx;
    f.rms = std::sqrt(std::max(0.0, syy - f.gamma * sxy) / double(count));
    f.samples = used;
    return f;
  };
  double best_dark = r.dark_level_dn;
  Fit best = fit(best_dark);
  for (double step : {r.dark_level_dn / 64, r.dark_level_dn / 2048}) {
    const double centre = best_dark;
    for (int i = -32; i <= 32; ++i) {
      const double dark_dn = centre + i * step;
      if (dark_dn < 0 || dark_dn > r.dark_level_dn) continue;
      const Fit f = fit(dark_dn);
      if (f.rms < best.rms) {
        best = f;
        best_dark = dark_dn;
      }
    }
  }
  if (best.samples < 100) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: the exposure series leaves fewer than 100 samples with three "
                     "unsaturated, non-dark exposures: widen the series and capture it again",
                     where);
  }
  r.dark_level_dn = best_dark;
  r.gamma = best.gamma;
  r.response_rms_percent = 100 * best.rms;
  return Ok();
}

// The target's samples under the arm's lamp: each sample's incidence, the lamp's axis and the
// modelled signal, and its measured signal per microsecond with the room's light removed.
class LampLight {
 public:
  LampLight(const RadiometricCalibration& r, const Target& target, const ArmCalibration& arm,
            const std::vector<float>& stray, double lamp_exposure_us,
            const RadiometryOptions& options)
      : r_(r),
        target_(target),
        pivot_(arm.camera_from_arm.translation()),
        lamp_exposure_us_(lamp_exposure_us),
        range_(r.full_scale_dn - r.dark_level_dn),
        options_(options) {
    for (float v : stray) stray_linear_.push_back(r.Linear(v));
  }

  // A sample's incidence and distance under a lamp, and its modelled signal per unit scale.
  struct Lit {
    double cos_theta, cos_alpha, model;  // model: rho/pi cos(theta) / d^2 (m^-2)
  };
  Lit At(const Sample& smp, const Eigen::Vector3d& lamp) const {
    const Eigen::Vector3d to_lamp = lamp - smp.point;
    const double d = to_lamp.norm();
    const Eigen::Vector3d axis = (pivot_ - lamp).normalized();
    const double cos_theta = target_.plane.normal.dot(to_lamp) / d;
    return Lit{cos_theta, std::max(1e-6, (-to_lamp).dot(axis) / d),
               r_.target_albedo / std::numbers::pi * cos_theta / (d * d * 1e-6)};
  }
  // The linear signal per microsecond of sample i's value v at exposure t, the room's light
  // removed (it scales with the exposure).
  double Signal(float v, size_t i, double t) const {
    return (r_.Linear(v) - stray_linear_[i] * t / lamp_exposure_us_) / t;
  }
  bool Usable(float v) const {
    const double n = (v - r_.dark_level_dn) / range_;
    return n >= options_.min_signal_fraction && n <= options_.max_signal_fraction;
  }
  // The signal the fitted lamp model predicts.
  double Modelled(const Sample& smp, const Eigen::Vector3d& lamp) const {
    const Lit g = At(smp, lamp);
    return r_.lamp_scale[size_t(smp.colour)] * g.model *
           std::pow(g.cos_alpha, r_.emission_exponent);
  }

 private:
  const RadiometricCalibration& r_;
  const Target& target_;
  Eigen::Vector3d pivot_;
  std::vector<double> stray_linear_;
  double lamp_exposure_us_, range_;
  const RadiometryOptions& options_;
};

Result<Eigen::Vector3d> LampOf(const EventDoc& e, const ArmCalibration& arm,
                               const std::string& where) {
  if (!e.data.contains("arm")) {
    return MakeError(ErrorCode::kCorrupt, "{}: event {} (step '{}') lacks its arm position", where,
                     e.seq_num, e.step_id);
  }
  return arm
      .LampPosition(e.data["arm"].value("azimuth_deg", 0.0),
                    e.data["arm"].value("elevation_deg", 0.0))
      .xyz;
}

// The lamp: log(s / (rho/pi cos(theta) / d^2)) = log K[colour] + m log cos(alpha), least squares
// over every sample and lamp position. Sets r's lamp scale, emission exponent, RMS and samples;
// `zenith`: the values under the plan's highest lamp position, and that lamp.
struct LampFit {
  std::vector<double> lamp_rms_percent;
  std::vector<float> zenith_values;
  Eigen::Vector3d zenith_lamp;
};
Result<LampFit> FitLamp(const RadiometryFrames& frames, const Target& target,
                        const LampLight& light, const ArmCalibration& arm, FrameReader& reader,
                        double lamp_exposure_us, const RadiometryOptions& options,
                        RadiometricCalibration& r, const std::string& where) {
  struct Row {
    int colour;
    double log_cos_alpha, y;
    size_t lamp;
  };
  std::vector<Row> rows;
  LampFit out;
  double highest_elevation = -1e9;
  for (size_t l = 0; l < frames.lamps.size(); ++l) {
    const EventDoc& e = *frames.lamps[l];
    TOILE_ASSIGN_OR_RETURN(const Eigen::Vector3d lamp, LampOf(e, arm, where));
    const double t = e.data.value("exposure_us", 0.0);
    if (std::abs(t - lamp_exposure_us) > 0.5) {
      return MakeError(ErrorCode::kCorrupt, "{}: the lamp frames' exposures differ (step '{}')",
                       where, e.step_id);
    }
    TOILE_ASSIGN_OR_RETURN(std::vector<float> values,
                           reader.Values(e, target.samples, options.sample_block_px));
    for (size_t i = 0; i < target.samples.size(); ++i) {
      if (!light.Usable(values[i])) continue;
      const LampLight::Lit g = light.At(target.samples[i], lamp);
      if (g.cos_theta <= 0.05) continue;
      rows.push_back({target.samples[i].colour, std::log(g.cos_alpha),
                      std::log(light.Signal(values[i], i, t) / g.model), l});
    }
    const double elevation = e.data["arm"].value("elevation_deg", 0.0);
    if (elevation > highest_elevation) {
      highest_elevation = elevation;
      out.zenith_values = std::move(values);
      out.zenith_lamp = lamp;
    }
  }
  if (rows.size() < 500) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: {} usable samples under the lamp (500 needed): the frames are too dark "
                     "or saturated; change the lamp exposure and capture again",
                     where, rows.size());
  }
  const int colour_count = reader.colours() == ColourLayout::kGrey ? 1 : 3;
  double lo = 1e9, hi = -1e9;
  for (const Row& row : rows) {
    lo = std::min(lo, row.log_cos_alpha);
    hi = std::max(hi, row.log_cos_alpha);
  }
  r.emission_exponent_fitted = hi - lo >= options.min_axis_spread;
  const int unknowns = colour_count + (r.emission_exponent_fitted ? 1 : 0);
  Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(unknowns, unknowns);
  Eigen::VectorXd atb = Eigen::VectorXd::Zero(unknowns);
  for (const Row& row : rows) {
    Eigen::VectorXd a = Eigen::VectorXd::Zero(unknowns);
    a(row.colour) = 1;
    if (r.emission_exponent_fitted) a(colour_count) = row.log_cos_alpha;
    ata += a * a.transpose();
    atb += a * row.y;
  }
  const Eigen::VectorXd solution = ata.ldlt().solve(atb);
  for (int c = 0; c < 3; ++c)
    r.lamp_scale[size_t(c)] = std::exp(solution(colour_count == 3 ? c : 0));
  r.emission_exponent = r.emission_exponent_fitted ? solution(colour_count) : 0;
  double squares = 0;
  std::vector<double> lamp_squares(frames.lamps.size(), 0);
  std::vector<int> lamp_count(frames.lamps.size(), 0);
  for (const Row& row : rows) {
    const double e = row.y - solution(row.colour) - r.emission_exponent * row.log_cos_alpha;
    squares += e * e;
    lamp_squares[row.lamp] += e * e;
    ++lamp_count[row.lamp];
  }
  r.rms_percent = 100 * std::sqrt(squares / double(rows.size()));
  r.samples = int(rows.size());
  for (size_t l = 0; l < frames.lamps.size(); ++l)
    out.lamp_rms_percent.push_back(lamp_count[l] ? 100 * std::sqrt(lamp_squares[l] / lamp_count[l])
                                                 : -1);
  return out;
}

// The lamp's output against its setting: signal = modelled * (setting / lamp_intensity)^p. Sets
// r's setting exponent (1 where the settings do not spread enough to fit it).
Status FitSettingExponent(const RadiometryFrames& frames, const Target& target,
                          const LampLight& light, const ArmCalibration& arm, FrameReader& reader,
                          const RadiometryOptions& options, RadiometricCalibration& r,
                          const std::string& where) {
  double sxy = 0, sxx = 0;
  for (const EventDoc* e : frames.settings) {
    const double setting = e->data.value("lamp_intensity", 0.0);
    if (!(setting > 0) || !e->data.contains("arm")) {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: event {} (step '{}') lacks its lamp setting or "
                       "arm position",
                       where, e->seq_num, e->step_id);
    }
    const double x = std::log(setting / r.lamp_intensity);
    const double t = e->data.value("exposure_us", 0.0);
    TOILE_ASSIGN_OR_RETURN(const std::vector<float> values,
                           reader.Values(*e, target.samples, options.sample_block_px));
    TOILE_ASSIGN_OR_RETURN(const Eigen::Vector3d lamp, LampOf(*e, arm, where));
    for (size_t i = 0; i < target.samples.size(); ++i) {
      if (!light.Usable(values[i])) continue;
      const double y =
          std::log(light.Signal(values[i], i, t) / light.Modelled(target.samples[i], lamp));
      sxy += x * y;
      sxx += x * x;
    }
  }
  r.setting_exponent_fitted = sxx > 0.1;
  r.setting_exponent = r.setting_exponent_fitted ? sxy / sxx : 1;
  return Ok();
}

}  // namespace

Status RadiometryOptions::Validate() const {
  return Check()
      .InRange("sample_block_px", sample_block_px, 2, 64)
      .That(sample_block_px % 2 == 0, "sample_block_px", "must be even (whole Bayer quads)")
      .InRange("target_margin_px", target_margin_px, 0, 100)
      .InRange("min_signal_fraction", min_signal_fraction, 0.0, 0.5)
      .InRange("max_signal_fraction", max_signal_fraction, 0.5, 1.0)
      .Positive("max_plane_residual_mm", max_plane_residual_mm)
      .Positive("min_axis_spread", min_axis_spread)
      .Positive("max_rms_percent", max_rms_percent)
      .Nested("decode", decode.Validate())
      .Nested("triangulation", triangulation.Validate())
      .Done();
}

Result<RadiometryResult> CalibrateRadiometry(const Recording& rec,
                                             const RigCalibration& calibration,
                                             const RadiometryOptions& options,
                                             const std::function<void(int, int)>& progress) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const std::string where = fmt::format("recording '{}'", rec.directory.string());
  const DescriptorDoc* stream = rec.FindStream("radiometry");
  if (!stream) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: no 'radiometry' stream: record the white target (toile sim scan --plan "
                     "radiometry, or the daemon's radiometry plan)",
                     where);
  }
  if (!calibration.has_projector() || !calibration.arm) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the radiometry needs the projector (the target's plane) and the arm (the "
                     "lamp's position) calibrated: run toile calibrate projector and toile "
                     "calibrate arm first");
  }
  const ArmCalibration& arm = *calibration.arm;
  RadiometricCalibration r;
  r.target_albedo = stream->configuration.value("target_albedo", 0.0);
  r.lamp_intensity = stream->configuration.value("lamp_intensity", 0.0);
  if (!(r.target_albedo > 0 && r.target_albedo <= 1) || !(r.lamp_intensity > 0)) {
    return MakeError(ErrorCode::kCorrupt,
                     "{}: the radiometry stream must give the target's albedo (0, 1] and the "
                     "lamp's setting",
                     where);
  }
  TOILE_ASSIGN_OR_RETURN(const RadiometryFrames frames, FindFrames(rec, where));
  FrameReader reader(rec, calibration.camera, where, frames.count(), progress);

  // The dark level (the dark frame's median); its frame tells the colour layout.
  {
    TOILE_ASSIGN_OR_RETURN(Image<float> frame, reader.Load(*frames.dark));
    std::vector<float> v(frame.values().begin(), frame.values().end());
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    r.dark_level_dn = v[v.size() / 2];
    r.full_scale_dn = reader.full_scale_dn();
  }
  const double lamp_exposure = frames.lamps.front()->data.value("exposure_us", 0.0);
  if (std::abs(frames.ambient->data.value("exposure_us", 0.0) - lamp_exposure) > 0.5) {
    return MakeError(ErrorCode::kCorrupt,
                     "{}: the ambient frame's exposure is not the lamp frames': capture it again",
                     where);
  }
  TOILE_ASSIGN_OR_RETURN(const Target target,
                         FindTarget(rec, calibration, options, reader.colours(), where));
  const int block = options.sample_block_px;
  // The room's light at the lamp frames' exposure, removed from each of them.
  TOILE_ASSIGN_OR_RETURN(std::vector<float> stray,
                         reader.Values(*frames.ambient, target.samples, block));
  {
    std::vector<std::vector<float>> series;
    std::vector<double> exposures;
    for (const EventDoc* e : frames.series) {
      TOILE_ASSIGN_OR_RETURN(std::vector<float> values, reader.Values(*e, target.samples, block));
      series.push_back(std::move(values));
      exposures.push_back(e->data.value("exposure_us", 0.0));
    }
    TOILE_RETURN_IF_ERROR(FitResponse(series, exposures, target.samples.size(), options, r, where));
  }
  const LampLight light(r, target, arm, stray, lamp_exposure, options);
  TOILE_ASSIGN_OR_RETURN(
      LampFit lamp, FitLamp(frames, target, light, arm, reader, lamp_exposure, options, r, where));
  RadiometryResult result;
  result.target = target.mask.Clone();
  result.lamp_rms_percent = std::move(lamp.lamp_rms_percent);
  // Measured over modelled under the highest lamp.
  result.zenith_ratio = Image<float>(target.mask.width(), target.mask.height(), 1, 0.f);
  for (size_t i = 0; i < target.samples.size(); ++i) {
    const Sample& smp = target.samples[i];
    const double ratio = light.Signal(lamp.zenith_values[i], i, lamp_exposure) /
                         light.Modelled(smp, lamp.zenith_lamp);
    for (int y = smp.y; y < smp.y + block; ++y)
      for (int x = smp.x; x < smp.x + block; ++x) result.zenith_ratio(x, y, 0) = float(ratio);
  }
  TOILE_RETURN_IF_ERROR(FitSettingExponent(frames, target, light, arm, reader, options, r, where));
  result.radiometry = r;
  Logger("calibration")
      ->info(
          "radiometry: dark {:.1f} DN, gamma {:.4f} ({:.2f} % RMS), lamp scale {:.5g} {:.5g} "
          "{:.5g}, emission exponent {:.3f}{}, setting exponent {:.4f}{}, {:.2f} % RMS over {} "
          "samples",
          r.dark_level_dn, r.gamma, r.response_rms_percent, r.lamp_scale[0], r.lamp_scale[1],
          r.lamp_scale[2], r.emission_exponent, r.emission_exponent_fitted ? "" : " (not fitted)",
          r.setting_exponent, r.setting_exponent_fitted ? "" : " (not fitted)", r.rms_percent,
          r.samples);
  if (r.rms_percent > options.max_rms_percent) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the lamp model fits the white target to {:.2f} % RMS (limit {:.2f} %): "
                     "shadows or stray light on the target, or a lamp that is not the arm's; "
                     "capture it again",
                     r.rms_percent, options.max_rms_percent);
  }
  return result;
}

Status WriteRadiometryFigures(const std::filesystem::path& directory,
                              const RadiometryResult& result) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  size_t sampled = 0;
  for (uint8_t v : result.target.values()) sampled += v != 0;
  const Image<uint8_t> target = processing::WithLegend(
      result.target,
      fmt::format("the white target's pixels sampled: {:.0f} % of the image",
                  100.0 * double(sampled) / double(std::max<size_t>(1, result.target.size()))),
      {{"sampled (on the target's plane, away from its edge)", {255, 255, 255}},
       {"not sampled", {0, 0, 0}}});
  TOILE_RETURN_IF_ERROR(WriteImage(directory / "radiometry_target.png", target.view()));
  const Image<float>& ratio = result.zenith_ratio;
  cv::Mat picture(ratio.height(), ratio.width(), CV_8UC3, cv::Scalar(40, 0, 0));
  for (int y = 0; y < ratio.height(); ++y)
    for (int x = 0; x < ratio.width(); ++x) {
      if (ratio(x, y, 0) <= 0) continue;
      const double v = std::clamp(127.5 + 127.5 * (ratio(x, y, 0) - 1) / 0.05, 0.0, 255.0);
      picture.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(v), uint8_t(v), uint8_t(v));
    }
  cv::putText(picture, "measured / modelled, highest lamp: grey 1, white +5 %, black -5 %", {8, 20},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 255, 255}, 1, cv::LINE_AA);
  return WriteBgrPicture(directory / "radiometry_ratio.png", picture);
}

}  // namespace toile::calibration
