#include "toile/processing/reflectance/reflectance.h"

#include <Imath/half.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <future>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "scan_frames.h"
#include "toile/core/image_io.h"
#include "toile/core/lafortune.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/reflectance/visibility.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// A sample's value (reflectance, 1/sr) as a half float: 11 bits of mantissa (5e-4 relative) are
// finer than any camera's noise, in half the memory (the band's samples are most of the fit's).
using SampleValue = Imath::half;
// The largest value a sample holds (half's largest finite one). No paint reflects that much; a
// sample beyond it (a lamp scale far too small) counts as saturated, not as infinite.
constexpr double kLargestSampleValue = 65504;
// A footprint with more of its weight than this on texels the heightfield does not hold: the
// sample mixes in another surface.
constexpr double kMixedWeight = 0.02;

// Why a sample is not fitted, as bits (a sample may have several reasons).
enum Bit : uint16_t {
  kOutsideBit = 1,
  kGrazingBit = 2,
  kOccludedBit = 4,
  kShadowedBit = 8,
  kSaturatedBit = 16,     // some colour saturated in every exposure, or beyond kLargestSampleValue
  kDarkBit = 32,          // every colour too dark
  kReliefShadowBit = 64,  // shadowed by the canvas's own relief (with kShadowedBit)
  kMixedBit = 128,        // the footprint reaches past the canvas's edge
  kPartlyShadowedBit = 256,  // lit at the texel, shadowed over part of its footprint
};
// A sample used only where a texel has too few without them.
constexpr uint16_t kSecondClass = kMixedBit | kPartlyShadowedBit;

SampleStatus PrimaryStatus(uint16_t bits) {
  if (bits & kOutsideBit) return SampleStatus::kOutside;
  if (bits & kGrazingBit) return SampleStatus::kGrazing;
  if (bits & kOccludedBit) return SampleStatus::kOccluded;
  if (bits & kShadowedBit) return SampleStatus::kShadowed;
  if (bits & kMixedBit) return SampleStatus::kMixed;
  if (bits & kPartlyShadowedBit) return SampleStatus::kPartlyShadowed;
  if (bits & kSaturatedBit) return SampleStatus::kSaturated;
  if (bits & kDarkBit) return SampleStatus::kDark;
  return SampleStatus::kOk;
}

struct Light {
  int view = 0;
  const ScanLight* scan = nullptr;
  Eigen::Vector3f lamp;  // canvas frame (mm)
  bool held_out = false;
};

struct View {
  const Recording* recording = nullptr;
  Rigid3<frame::View, frame::Canvas> view_from_canvas;
  Eigen::Vector3f centre;  // canvas frame
  ScanLights scan;
};
struct Texel {
  int i = 0, j = 0;
  Eigen::Vector3f point;  // canvas frame
};
// Texel (i, j)'s point on the relief, canvas frame: where its samples and its shadow rays start.
Eigen::Vector3f TexelPoint(const Heightfield& hf, int i, int j) {
  const Eigen::Vector2d uv = hf.TexelToCanvas(i, j);
  return {float(uv.x()), float(uv.y()), hf.height(i, j)};
}

// The weight of the texel at offset `d` in a Gaussian footprint of `sigma` texels over the
// normals interpolated linearly between texels: E[hat(X - d)], X ~ N(0, sigma^2), in closed form
// from the integrals of (x - c) over the hat's two ramps.
double FootprintWeight(int d, double sigma) {
  if (sigma <= 1e-6) return d == 0 ? 1 : 0;
  auto pdf = [&](double x) {
    return std::exp(-0.5 * x * x / (sigma * sigma)) / (sigma * 2.5066282746310002);
  };
  auto cdf = [&](double x) { return 0.5 * (1 + std::erf(x / (sigma * std::sqrt(2.0)))); };
  auto ramp = [&](double a, double b, double c) {  // integral over [a, b] of (x - c) pdf(x)
    return sigma * sigma * (pdf(a) - pdf(b)) - c * (cdf(b) - cdf(a));
  };
  return ramp(d - 1, d, d - 1) - ramp(d, d + 1, d + 1);
}

// The texels past the canvas's edge: the invalid ones the grid's border reaches (a hole inside
// the canvas is paint the camera did not see, not another surface).
Image<uint8_t> BeyondTheCanvas(const Heightfield& hf) {
  cv::Mat open(hf.height_texels() + 2, hf.width() + 2, CV_8U, cv::Scalar(1));
  for (int j = 0; j < hf.height_texels(); ++j)
    for (int i = 0; i < hf.width(); ++i) open.at<uint8_t>(j + 1, i + 1) = hf.valid(i, j) ? 0 : 1;
  cv::floodFill(open, cv::Point(0, 0), cv::Scalar(2), nullptr, cv::Scalar(0), cv::Scalar(0), 4);
  Image<uint8_t> beyond(hf.width(), hf.height_texels(), 1, uint8_t(0));
  for (int j = 0; j < hf.height_texels(); ++j)
    for (int i = 0; i < hf.width(); ++i) beyond(i, j) = open.at<uint8_t>(j + 1, i + 1) == 2;
  return beyond;
}

// The normal the sample of texel (i, j) sees: the heightfield's normals averaged over the
// sample's footprint (sigma_u x sigma_v texels), over the valid texels it reaches; `beyond`: the
// footprint's weight past the canvas's edge (off the grid or on `outside`), where the pixel sees
// another surface (the frame's rabbet).
Eigen::Vector3f FootprintNormal(const Heightfield& hf, const Image<uint8_t>& outside, int i, int j,
                                double sigma_u, double sigma_v, double& beyond) {
  constexpr int kReach = 2;
  double wu[2 * kReach + 1], wv[2 * kReach + 1];
  for (int d = -kReach; d <= kReach; ++d) {
    wu[d + kReach] = FootprintWeight(d, sigma_u);
    wv[d + kReach] = FootprintWeight(d, sigma_v);
  }
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  beyond = 0;
  for (int dj = -kReach; dj <= kReach; ++dj)
    for (int di = -kReach; di <= kReach; ++di) {
      const int x = i + di, y = j + dj;
      const double weight = wu[di + kReach] * wv[dj + kReach];
      if (weight < 1e-4) continue;
      if (x < 0 || y < 0 || x >= hf.width() || y >= hf.height_texels() || outside(x, y)) {
        beyond += weight;
        continue;
      }
      if (!hf.valid(x, y)) continue;
      sum += float(weight) *
             Eigen::Vector3f(hf.normal(x, y, 0), hf.normal(x, y, 1), hf.normal(x, y, 2));
    }
  return sum.norm() > 0
             ? sum.normalized()
             : Eigen::Vector3f(hf.normal(i, j, 0), hf.normal(i, j, 1), hf.normal(i, j, 2))
                   .normalized();
}
// Irradiance of the lamp at a point, per unit of LampScale: cos(theta) / d^2 (d in metres)
// times the falloff off the lamp's axis (towards the arm's pivot).
struct Irradiance {
  Eigen::Vector3f l;  // unit, towards the lamp (canvas frame)
  float geometric = 0;
};

Irradiance IrradianceAt(const Eigen::Vector3f& p, const Eigen::Vector3f& normal,
                        const Eigen::Vector3f& lamp, const Eigen::Vector3f& pivot,
                        double emission_exponent) {
  Irradiance out;
  const Eigen::Vector3f to_lamp = lamp - p;
  const float d = to_lamp.norm();
  out.l = to_lamp / d;
  const float cos_theta = out.l.dot(normal);
  float falloff = 1;
  if (emission_exponent != 0) {
    const Eigen::Vector3f axis = (pivot - lamp).normalized();
    falloff = std::pow(std::max(1e-3f, -out.l.dot(axis)), float(emission_exponent));
  }
  const float d_m = d * 1e-3f;
  out.geometric = cos_theta / (d_m * d_m) * falloff;
  return out;
}

// The shadow rays of one lamp position, each traced once: the ray from a texel serves its own
// sample and its four neighbours' footprints (FootprintShadow asks for a texel's ray and its
// neighbours'), so a lit texel costs one ray, not five. Shared, Reset traces them all; a texel
// outside the rows it traced is traced when asked. Safe to ask from several threads: two that
// ask for the same untraced ray at once both trace it and find the same. Not shared, every
// question traces its ray (the per-texel baseline).
class LampShadows {
 public:
  LampShadows(const Heightfield& hf, const Occluders& occluders, bool shared)
      : hf_(hf), occluders_(occluders), shared_(shared) {
    if (shared_)
      known_ = std::vector<std::atomic<uint8_t>>(2 * size_t(hf.width()) * hf.height_texels());
  }
  // A new lamp position. Shared, every valid texel's rays are traced at once, a row of texels
  // as coherent packets: past the canvas and its surroundings, then, where those hide the lamp,
  // past the canvas alone (a ray that nothing hides, the canvas alone does not).
  // Rows [rows_begin, rows_end) are those of the band's texels and their neighbours.
  void Reset(const Eigen::Vector3f& lamp, int rows_begin, int rows_end) {
    lamp_ = lamp;
    if (!shared_) return;
    const int w = hf_.width();
    tbb::parallel_for(std::max(rows_begin, 0), std::min(rows_end, hf_.height_texels()), [&](int j) {
      std::vector<Eigen::Vector3f> from;
      std::vector<int> column;
      for (int i = 0; i < w; ++i) {
        if (!hf_.valid(i, j)) {
          known_[Slot(i, j, false)].store(kUnknown, std::memory_order_relaxed);
          known_[Slot(i, j, true)].store(kUnknown, std::memory_order_relaxed);
          continue;
        }
        from.push_back(TexelPoint(hf_, i, j));
        column.push_back(i);
      }
      std::vector<uint8_t> hidden(from.size());
      occluders_.OccludedToward(from, lamp_, false, hidden);
      std::vector<Eigen::Vector3f> behind;
      std::vector<int> behind_column;
      for (size_t n = 0; n < column.size(); ++n) {
        known_[Slot(column[n], j, false)].store(hidden[n] ? kHidden : kSeen,
                                                std::memory_order_relaxed);
        if (!hidden[n]) {
          known_[Slot(column[n], j, true)].store(kSeen, std::memory_order_relaxed);
        } else {
          behind.push_back(from[n]);
          behind_column.push_back(column[n]);
        }
      }
      std::vector<uint8_t> by_canvas(behind.size());
      occluders_.OccludedToward(behind, lamp_, true, by_canvas);
      for (size_t n = 0; n < behind.size(); ++n)
        known_[Slot(behind_column[n], j, true)].store(by_canvas[n] ? kHidden : kSeen,
                                                      std::memory_order_relaxed);
    });
  }
  // Whether the lamp is hidden from texel (i, j)'s point.
  bool Occluded(int i, int j, bool canvas_only) {
    if (!shared_) return Trace(i, j, canvas_only);
    std::atomic<uint8_t>& k = known_[Slot(i, j, canvas_only)];
    uint8_t v = k.load(std::memory_order_relaxed);
    if (v == kUnknown) {
      v = Trace(i, j, canvas_only) ? kHidden : kSeen;
      k.store(v, std::memory_order_relaxed);
    }
    return v == kHidden;
  }

 private:
  static constexpr uint8_t kUnknown = 0, kSeen = 1, kHidden = 2;
  size_t Slot(int i, int j, bool canvas_only) const {
    return 2 * (size_t(j) * hf_.width() + i) + canvas_only;
  }
  bool Trace(int i, int j, bool canvas_only) const {
    return occluders_.Occluded(TexelPoint(hf_, i, j), lamp_, canvas_only);
  }

  const Heightfield& hf_;
  const Occluders& occluders_;
  const bool shared_;
  Eigen::Vector3f lamp_ = Eigen::Vector3f::Zero();
  std::vector<std::atomic<uint8_t>> known_;  // per texel, all relief and the canvas's alone
};

// Whether the lamp is hidden from the texel (kShadowedBit) or else from any of its four
// neighbours (kPartlyShadowedBit): a sample's footprint reaches into them, and a shadow's edge
// across it darkens the sample in part.
uint16_t FootprintShadow(const Heightfield& hf, LampShadows& shadows, const Texel& tx,
                         bool canvas_only) {
  if (shadows.Occluded(tx.i, tx.j, canvas_only)) return kShadowedBit;
  static constexpr int kOffsets[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  for (const auto& d : kOffsets) {
    const int i = tx.i + d[0], j = tx.j + d[1];
    if (i < 0 || j < 0 || i >= hf.width() || j >= hf.height_texels() || !hf.valid(i, j)) continue;
    if (shadows.Occluded(i, j, canvas_only)) return kPartlyShadowedBit;
  }
  return 0;
}

// The texel's photometric normal (canvas frame) from the samples its fit used: each value less
// what the fitted lobe explains, times the cosine that the irradiance divided it by, is
// Lambert's shading a (n . l), summed over the colours.
std::optional<PhotometricNormal> TexelPhotometricNormal(
    const Texel& tx, const std::vector<Light>& lights, const std::vector<View>& views,
    const uint16_t* bits, const SampleValue* values, const Eigen::Matrix3f* tangents,
    uint16_t reject, const LafortuneMaterial& m, const PhotometricNormalOptions& options) {
  std::vector<Eigen::Vector3f> to_lamp;
  std::vector<float> shading, specular;
  for (size_t k = 0; k < lights.size(); ++k) {
    const float v[3] = {values[3 * k], values[3 * k + 1], values[3 * k + 2]};
    if (lights[k].held_out || (bits[k] & reject) || !std::isfinite(v[0]) || !std::isfinite(v[1]) ||
        !std::isfinite(v[2]))
      continue;
    const size_t view = size_t(lights[k].view);
    const Eigen::Vector3f l = (lights[k].lamp - tx.point).normalized();
    const Eigen::Vector3f vd = tangents[view] * (views[view].centre - tx.point).normalized();
    const Eigen::Vector3f ld = tangents[view] * l;
    const double vv[3] = {vd.x(), vd.y(), vd.z()}, ll[3] = {ld.x(), ld.y(), ld.z()};
    const auto f = LafortuneBrdfRgb(m, vv, ll);
    double value = 0, lobe = 0;
    for (int c = 0; c < 3; ++c) {
      value += v[c];
      lobe += f[c] - m.rho_d[c];
    }
    to_lamp.push_back(l);
    shading.push_back(float((value - lobe) * ld.z()));
    specular.push_back(value > 0 ? float(lobe / value) : 1.f);
  }
  return EstimatePhotometricNormal({to_lamp, shading, specular}, options);
}

}  // namespace

ReflectanceMaps ReflectanceMaps::Empty(int w, int h) {
  ReflectanceMaps maps;
  maps.rho_d = Image<float>(w, h, 3, kNaN);
  maps.rho_s = Image<float>(w, h, 3, kNaN);
  maps.lobe = Image<float>(w, h, 4, kNaN);
  maps.residual = Image<float>(w, h, 1, kNaN);
  maps.samples = Image<float>(w, h, 1, 0.f);
  maps.holdout_rms = Image<float>(w, h, 1, kNaN);
  maps.fitted = Image<uint8_t>(w, h, 1, uint8_t(0));
  maps.shadowed = Image<uint8_t>(w, h, 1, uint8_t(0));
  maps.normal = Image<float>(w, h, 3, kNaN);
  return maps;
}

Status ReflectanceOptions::Validate() const {
  return Check()
      .InRange("holdout", holdout, 0, 1000)
      .InOpenRange("max_signal_fraction", max_signal_fraction, 0.0, 1.0)
      .NonNegative("min_signal_dn", min_signal_dn)
      .InRange("min_cos", min_cos, 0.0, 0.99)
      .NonNegative("image_margin_px", image_margin_px)
      .InRange("footprint_px", footprint_px, 0.0, 2.0)
      .InRange("max_sample_memory_mb", max_sample_memory_mb, 4, 1 << 20)
      .InRange("shadowed_texel_lights", shadowed_texel_lights, 1, 255)
      .Nested("fit", fit.Validate())
      .Nested("normals", normals.Validate())
      .Done();
}

Result<ReflectanceResult> FitReflectance(const std::vector<ReflectanceView>& scans,
                                         const Heightfield& hf, const Heightfield* surroundings,
                                         const RigCalibration& calibration,
                                         const ReflectanceOptions& options,
                                         const std::function<void(int, int)>& progress,
                                         std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  auto log = Logger("processing.reflectance");
  if (!calibration.arm || !calibration.radiometry) {
    return MakeError(
        ErrorCode::kInvalidArgument, "the calibration has no {}: run `toile calibrate {}` first",
        !calibration.arm ? "arm (the lamp's positions)" : "radiometry (the lamp's output)",
        !calibration.arm ? "arm" : "radiometry");
  }
  if (scans.empty()) return MakeError(ErrorCode::kInvalidArgument, "no reflectance scan given");
  if (hf.ValidCount() == 0)
    return MakeError(ErrorCode::kInvalidArgument, "the heightfield has no valid texel");
  const RadiometricCalibration& radiometry = *calibration.radiometry;
  const ArmCalibration& arm = *calibration.arm;
  const PinholeIntrinsics& camera = calibration.camera;
  const auto camera_from_canvas = hf.canvas_from_camera.Inverse();
  const Eigen::Vector3f pivot =
      (hf.canvas_from_camera * arm.camera_from_arm.origin()).xyz.cast<float>();

  // The scans' lights.
  std::vector<View> views(scans.size());
  std::vector<Light> lights;
  for (size_t s = 0; s < scans.size(); ++s) {
    View& view = views[s];
    view.recording = scans[s].recording;
    view.view_from_canvas = scans[s].view_from_camera * camera_from_canvas;
    view.centre =
        (hf.canvas_from_camera * scans[s].view_from_camera.Inverse().origin()).xyz.cast<float>();
    TOILE_ASSIGN_OR_RETURN(view.scan, ReadScanLights(*view.recording, calibration));
    if (view.scan.ambient.empty()) {
      log->warn("{}: no ambient frame: the room's stray light stays in the reflectance",
                view.recording->directory.string());
    }
  }
  for (size_t s = 0; s < views.size(); ++s)
    for (const ScanLight& l : views[s].scan.lights)
      lights.push_back({int(s), &l, (hf.canvas_from_camera * l.lamp).xyz.cast<float>(), false});
  ReflectanceResult result;
  ReflectanceReport& report = result.report;
  report.views = int(views.size());
  report.lights = int(lights.size());
  for (size_t k = 0; k < lights.size(); ++k) {
    lights[k].held_out = options.holdout > 0 && int(k) % options.holdout == options.holdout - 1;
    report.held_out_lights += lights[k].held_out;
  }
  for (const View& v : views) report.ambient_frames += v.scan.ambient.size();

  // The texels.
  std::vector<Texel> texels;
  for (int j = 0; j < hf.height_texels(); ++j)
    for (int i = 0; i < hf.width(); ++i) {
      if (!hf.valid(i, j)) continue;
      texels.push_back({i, j, TexelPoint(hf, i, j)});
    }
  report.texels = texels.size();
  TOILE_ASSIGN_OR_RETURN(Occluders occluders, Occluders::Build(hf, surroundings));
  const Image<uint8_t> outside = BeyondTheCanvas(hf);
  log->info("{} texels, {} lights from {} viewpoint(s), {} held out; relief of {} triangles{}",
            texels.size(), lights.size(), views.size(), report.held_out_lights,
            occluders.triangles(), occluders.has_surroundings() ? " with its surroundings" : "");

  const int w = hf.width(), h = hf.height_texels();
  result.maps = ReflectanceMaps::Empty(w, h);
  ReflectanceMaps& maps = result.maps;

  const size_t L = lights.size(), V = views.size();
  const size_t bytes_per_texel =
      L * (3 * sizeof(SampleValue) + sizeof(uint16_t)) +
      V * (2 * sizeof(float) + sizeof(uint16_t) + sizeof(Eigen::Matrix3f));
  const size_t band = std::max<size_t>(
      1, size_t(options.max_sample_memory_mb) * (size_t(1) << 20) / bytes_per_texel);
  const double range = radiometry.full_scale_dn - radiometry.dark_level_dn;
  const float saturation = float(radiometry.full_scale_dn * options.max_signal_fraction);
  const LinearResponse linear(radiometry);
  const float min_cos = float(options.min_cos);
  size_t frames_total = 0;
  for (const Light& l : lights) frames_total += l.scan->exposures.size();
  for (const View& v : views) frames_total += v.scan.ambient.size();
  const size_t bands = (texels.size() + band - 1) / band;
  frames_total *= bands;
  int frames_done = 0;
  double squared_error_all = 0, squared_error_shadowed = 0;
  std::mutex light_mutex;  // the held-out lights' errors, merged from the fit's threads
  std::vector<double> holdout_sse(lights.size(), 0.0);
  std::vector<size_t> holdout_count(lights.size(), 0);
  std::vector<float> residuals;

  LampShadows shadows(hf, occluders, options.share_footprint_rays);
  auto load = [&](const Recording& rec, const EventDoc& e) -> Result<ScanFrame> {
    if (stop.stop_requested())
      return MakeError(ErrorCode::kCancelled, "the reflectance fit was cancelled");
    TOILE_ASSIGN_OR_RETURN(ScanFrame f, LoadScanFrame(rec, e, camera));
    if (progress) progress(++frames_done, int(frames_total));
    return f;
  };

  for (size_t b0 = 0; b0 < texels.size(); b0 += band) {
    const size_t n = std::min(band, texels.size() - b0);
    ++report.bands;
    const auto t0 = std::chrono::steady_clock::now();
    // Per texel and view: where it falls in the image, and whether the camera sees it.
    std::vector<float> pixel(n * V * 2);
    std::vector<uint16_t> view_bits(n * V, 0);
    std::vector<Eigen::Matrix3f> tangents(n * V);  // per texel and view: its samples' tangent frame
    for (size_t v = 0; v < V; ++v) {
      tbb::parallel_for(size_t(0), n, [&](size_t t) {
        const Texel& tx = texels[b0 + t];
        uint16_t& bits = view_bits[t * V + v];
        auto project = [&](const Eigen::Vector3f& q) {
          return camera.Project(
              (views[v].view_from_canvas * Point3<frame::Canvas>(q.cast<double>())).xyz);
        };
        const auto p = project(tx.point);
        // The footprint on the canvas: footprint_px through the image's scale there.
        double sigma_u = 0, sigma_v = 0;
        const auto pu = project(tx.point + Eigen::Vector3f(float(hf.pitch_mm), 0, 0));
        const auto pv = project(tx.point + Eigen::Vector3f(0, float(hf.pitch_mm), 0));
        if (p && pu && pv && options.footprint_px > 0) {
          Eigen::Matrix2d texel_to_pixel;
          texel_to_pixel << *pu - *p, *pv - *p;
          if (std::abs(texel_to_pixel.determinant()) > 1e-9) {
            const Eigen::Matrix2d inverse = texel_to_pixel.inverse();
            const Eigen::Matrix2d cov =
                options.footprint_px * options.footprint_px * inverse * inverse.transpose();
            sigma_u = std::sqrt(cov(0, 0));
            sigma_v = std::sqrt(cov(1, 1));
          }
        }
        double beyond = 0;
        tangents[t * V + v] =
            TangentFrame(FootprintNormal(hf, outside, tx.i, tx.j, sigma_u, sigma_v, beyond));
        if (beyond > kMixedWeight) bits |= kMixedBit;
        const Eigen::Vector3f to_view = views[v].centre - tx.point;
        if (to_view.normalized().dot(tangents[t * V + v].row(2)) < min_cos) bits |= kGrazingBit;
        const double m = options.image_margin_px;
        if (!p || p->x() < m || p->y() < m || p->x() > camera.width - 1 - m ||
            p->y() > camera.height - 1 - m) {
          bits |= kOutsideBit;
          return;
        }
        pixel[2 * (t * V + v)] = float(p->x());
        pixel[2 * (t * V + v) + 1] = float(p->y());
        if (!(bits & kGrazingBit) && occluders.Occluded(tx.point, views[v].centre))
          bits |= kOccludedBit;
      });
    }
    std::vector<SampleValue> values(n * L * 3, SampleValue(kNaN));
    std::vector<uint16_t> bits(n * L, 0);
    for (size_t v = 0; v < V; ++v) {
      std::map<int, ScanFrame> ambient;
      for (const auto& [index, e] : views[v].scan.ambient) {
        TOILE_ASSIGN_OR_RETURN(ScanFrame f, load(*views[v].recording, *e));
        ambient.emplace(index, std::move(f));
      }
      // The view's lights in order, each one's photos read while the one before is sampled.
      std::vector<size_t> order;
      for (size_t k = 0; k < L; ++k)
        if (lights[k].view == int(v)) order.push_back(k);
      auto read_light = [&](size_t k) -> Result<std::vector<ScanFrame>> {
        std::vector<ScanFrame> frames;
        for (const ScanExposure& x : lights[k].scan->exposures) {
          TOILE_ASSIGN_OR_RETURN(ScanFrame f, load(*views[v].recording, *x.event));
          frames.push_back(std::move(f));
        }
        return frames;
      };
      std::future<Result<std::vector<ScanFrame>>> next;
      if (!order.empty()) next = std::async(std::launch::async, read_light, order.front());
      for (size_t o = 0; o < order.size(); ++o) {
        const size_t k = order[o];
        const Light& light = lights[k];
        TOILE_ASSIGN_OR_RETURN(const std::vector<ScanFrame> frames, next.get());
        if (o + 1 < order.size()) next = std::async(std::launch::async, read_light, order[o + 1]);
        std::array<double, 3> scale;
        for (int c = 0; c < 3; ++c) scale[c] = radiometry.LampScale(c, light.scan->setting);
        shadows.Reset(light.lamp, texels[b0].j - 1, texels[b0 + n - 1].j + 2);
        tbb::parallel_for(size_t(0), n, [&](size_t t) {
          const Texel& tx = texels[b0 + t];
          uint16_t out = view_bits[t * V + v];
          if (out & kOutsideBit) {
            bits[t * L + k] = out;
            return;
          }
          const Eigen::Vector3f normal = tangents[t * V + v].row(2);
          const Irradiance irr =
              IrradianceAt(tx.point, normal, light.lamp, pivot, radiometry.emission_exponent);
          if (irr.l.dot(normal) < min_cos) out |= kGrazingBit;
          if (!(out & kGrazingBit)) {
            out |= FootprintShadow(hf, shadows, tx, false);
            if ((out & (kShadowedBit | kPartlyShadowedBit)) &&
                FootprintShadow(hf, shadows, tx, true))
              out |= kReliefShadowBit;
          }
          if (out & kGrazingBit) {
            bits[t * L + k] = out;
            return;
          }
          const double x = pixel[2 * (t * V + v)], y = pixel[2 * (t * V + v) + 1];
          int dark = 0;
          for (int c = 0; c < 3; ++c) {
            const MergedColour m = MergeColour(*light.scan, frames, ambient, linear, saturation,
                                               options.min_signal_dn, c, x, y);
            const double value = m.radiance / (scale[c] * irr.geometric);
            const bool beyond = !m.dark && !m.saturated && std::abs(value) > kLargestSampleValue;
            if (m.saturated || beyond) out |= kSaturatedBit;
            dark += m.dark;
            values[(t * L + k) * 3 + c] = m.saturated || m.dark || beyond ? kNaN : float(value);
          }
          if (dark == 3) out |= kDarkBit;
          bits[t * L + k] = out;
        });
      }
    }
    const auto t1 = std::chrono::steady_clock::now();
    for (size_t t = 0; t < n * L; ++t) ++report.samples[size_t(PrimaryStatus(bits[t]))];

    // The fit, and the held-out lights against it.
    // First-class samples, and with them the second class where a texel has too few.
    const uint16_t reject_second =
        kOutsideBit | kGrazingBit | (options.shadow_rejection ? kOccludedBit | kShadowedBit : 0);
    const uint16_t reject = reject_second | kMixedBit |
                            (options.shadow_rejection ? uint16_t(kPartlyShadowedBit) : uint16_t(0));
    struct Score {
      double all = 0, shadowed = 0;
      size_t n_all = 0, n_shadowed = 0;
    };
    std::vector<float> band_residuals(n, kNaN);
    std::vector<Score> scores(n);
    std::vector<uint8_t> second_class(n, 0);  // fitted with its mixed or partly shadowed samples
    std::vector<uint8_t> has_normal(n, 0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
          std::vector<float> px, py, pz, value[3], vx, vy, vz;
          std::vector<double> light_sse(L, 0.0);
          std::vector<size_t> light_count(L, 0);
          for (size_t t = r.begin(); t < r.end(); ++t) {
            const Texel& tx = texels[b0 + t];
            const Eigen::Matrix3f* frames = &tangents[t * V];
            const SampleValue* texel_values = &values[t * L * 3];
            const uint16_t* texel_bits = &bits[t * L];
            auto gather = [&](uint16_t rejected) {
              px.clear();
              py.clear();
              pz.clear();
              vx.clear();
              vy.clear();
              vz.clear();
              for (auto& v : value) v.clear();
              for (size_t k = 0; k < L; ++k) {
                const uint16_t s = texel_bits[k];
                if (lights[k].held_out || (s & rejected)) continue;
                const Eigen::Matrix3f& frame = frames[size_t(lights[k].view)];
                const Eigen::Vector3f vd =
                    frame * (views[size_t(lights[k].view)].centre - tx.point).normalized();
                const Eigen::Vector3f ld = frame * (lights[k].lamp - tx.point).normalized();
                px.push_back(vd.x() * ld.x());
                py.push_back(vd.y() * ld.y());
                pz.push_back(vd.z() * ld.z());
                vx.push_back(vd.x());
                vy.push_back(vd.y());
                vz.push_back(vd.z());
                for (int c = 0; c < 3; ++c) value[c].push_back(texel_values[k * 3 + c]);
              }
              int fewest = int(px.size());
              for (const auto& v : value)
                fewest = std::min(fewest, int(std::count_if(v.begin(), v.end(), [](float x) {
                                    return std::isfinite(x);
                                  })));
              return fewest;
            };
            int shadowed = 0;
            for (size_t k = 0; k < L; ++k) {
              const uint16_t s = bits[t * L + k];
              if (!lights[k].held_out)
                shadowed += (s & kReliefShadowBit) && !(s & (kOutsideBit | kGrazingBit));
            }
            second_class[t] = gather(reject) < options.fit.min_samples &&
                              gather(reject_second) >= options.fit.min_samples;
            TexelSamples samples{
                int(px.size()), px, py, pz, {value[0], value[1], value[2]}, vx, vy, vz};
            const LafortuneFit fit = FitLafortune(samples, options.fit);
            maps.shadowed(tx.i, tx.j) = uint8_t(std::min(shadowed, 255));
            if (!fit.fitted) continue;
            const std::optional<PhotometricNormal> normal = TexelPhotometricNormal(
                tx, lights, views, texel_bits, texel_values, frames,
                second_class[t] ? reject_second : reject, fit.material, options.normals);
            const LafortuneMaterial& m = fit.material;
            for (int c = 0; c < 3; ++c) {
              maps.rho_d(tx.i, tx.j, c) = float(m.rho_d[c]);
              maps.rho_s(tx.i, tx.j, c) = float(m.rho_s[c]);
            }
            maps.lobe(tx.i, tx.j, 0) = float(m.lobe.cx);
            maps.lobe(tx.i, tx.j, 1) = float(m.lobe.cy);
            maps.lobe(tx.i, tx.j, 2) = float(m.lobe.cz);
            maps.lobe(tx.i, tx.j, 3) = float(m.lobe.k);
            maps.residual(tx.i, tx.j) = float(fit.rms);
            maps.samples(tx.i, tx.j) = float(fit.samples);
            maps.fitted(tx.i, tx.j) = 255;
            band_residuals[t] = float(fit.rms);
            if (normal) {
              for (int c = 0; c < 3; ++c) maps.normal(tx.i, tx.j, c) = normal->normal[c];
              has_normal[t] = 1;
            }
            // Held-out lights, as images of the longest exposure.
            for (size_t k = 0; k < L; ++k) {
              const uint16_t s = texel_bits[k];
              if (!lights[k].held_out ||
                  (s & (kOutsideBit | kGrazingBit | kOccludedBit | kShadowedBit | kSecondClass)))
                continue;
              const View& view = views[size_t(lights[k].view)];
              const Eigen::Matrix3f& frame = frames[size_t(lights[k].view)];
              const Irradiance irr = IrradianceAt(tx.point, frame.row(2), lights[k].lamp, pivot,
                                                  radiometry.emission_exponent);
              const Eigen::Vector3f vd = frame * (view.centre - tx.point).normalized();
              const Eigen::Vector3f ld = frame * irr.l;
              const double vv[3] = {vd.x(), vd.y(), vd.z()}, ll[3] = {ld.x(), ld.y(), ld.z()};
              const auto f = LafortuneBrdfRgb(m, vv, ll);
              for (int c = 0; c < 3; ++c) {
                const float measured = texel_values[k * 3 + c];
                if (!std::isfinite(measured)) continue;
                const double to_image = radiometry.LampScale(c, lights[k].scan->setting) *
                                        irr.geometric * view.scan.longest_exposure_us / range;
                const double a = std::clamp(measured * to_image, 0.0, 1.0),
                             p = std::clamp(f[c] * to_image, 0.0, 1.0);
                scores[t].all += (a - p) * (a - p);
                ++scores[t].n_all;
                light_sse[k] += (a - p) * (a - p);
                ++light_count[k];
                if (shadowed >= options.shadowed_texel_lights) {
                  scores[t].shadowed += (a - p) * (a - p);
                  ++scores[t].n_shadowed;
                }
              }
            }
          }
          std::lock_guard lock(light_mutex);
          for (size_t k = 0; k < L; ++k) {
            holdout_sse[k] += light_sse[k];
            holdout_count[k] += light_count[k];
          }
        });
    for (size_t t = 0; t < n; ++t) {
      if (std::isfinite(band_residuals[t])) {
        ++report.fitted;
        report.fitted_second_class += second_class[t];
        report.photometric_normals += has_normal[t];
        residuals.push_back(band_residuals[t]);
      } else {
        ++report.too_few;
      }
      if (scores[t].n_all > 0) {
        maps.holdout_rms(texels[b0 + t].i, texels[b0 + t].j) =
            float(std::sqrt(scores[t].all / double(scores[t].n_all)));
      }
      squared_error_all += scores[t].all;
      squared_error_shadowed += scores[t].shadowed;
      report.holdout_samples += scores[t].n_all;
      report.holdout_shadowed_texel_samples += scores[t].n_shadowed;
    }
    const auto t2 = std::chrono::steady_clock::now();
    report.sample_seconds += std::chrono::duration<double>(t1 - t0).count();
    report.fit_seconds += std::chrono::duration<double>(t2 - t1).count();
  }
  auto psnr = [](double sse, size_t count) {
    return count && sse > 0 ? 10 * std::log10(double(count) / sse) : 0.0;
  };
  report.holdout_psnr_db = psnr(squared_error_all, report.holdout_samples);
  report.holdout_psnr_shadowed_texels_db =
      psnr(squared_error_shadowed, report.holdout_shadowed_texel_samples);
  const Eigen::Vector2d centre =
      hf.TexelToCanvas(0.5 * (hf.width() - 1), 0.5 * (hf.height_texels() - 1));
  for (size_t k = 0; k < lights.size(); ++k) {
    if (!lights[k].held_out) continue;
    const Eigen::Vector3d l =
        lights[k].lamp.cast<double>() - Eigen::Vector3d(centre.x(), centre.y(), 0);
    report.holdout_lights.push_back({int(k), std::asin(l.z() / l.norm()) * 180 / std::numbers::pi,
                                     std::atan2(l.y(), l.x()) * 180 / std::numbers::pi,
                                     psnr(holdout_sse[k], holdout_count[k]), holdout_count[k]});
  }
  if (!residuals.empty()) {
    std::nth_element(residuals.begin(), residuals.begin() + residuals.size() / 2, residuals.end());
    report.rms_median = residuals[residuals.size() / 2];
  }
  log->info("fitted {} of {} texels ({} with too few samples) in {:.2f} s + {:.2f} s; {}",
            report.fitted, report.texels, report.too_few, report.sample_seconds, report.fit_seconds,
            report.held_out_lights > 0 ? fmt::format("held-out PSNR {:.2f} dB over {} lights",
                                                     report.holdout_psnr_db, report.held_out_lights)
                                       : std::string("no light held out (no held-out PSNR)"));
  return result;
}

}  // namespace toile::processing
