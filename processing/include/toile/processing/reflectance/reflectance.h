// The reflectance fit (the paper's sections 4.4 and 5.4): for every texel of the heightfield,
// its point (at its measured height) projected into every lamp photo of every viewpoint,
// sampled bilinearly per colour; exposures merged to linear radiance (the longest unsaturated
// one; the ambient frame of the same exposure subtracted); divided by the lamp's irradiance
// (calibrated output per colour and setting, cos theta / d^2, the falloff off its axis) ->
// reflectance samples with v and l in the texel's tangent frame. Samples whose light is shadowed
// by the relief or whose view is occluded (rays against it, visibility.h) are rejected, as are
// saturated and too dark ones. Then the Lafortune fit per texel (lafortune_fit.h).
//
// Memory is bounded: the texels are taken in bands whose samples fit `max_sample_memory_mb`,
// and each band reads every photo once, one light at a time.
#pragma once

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <stop_token>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/processing/heightfield/heightfield.h"
#include "toile/processing/reflectance/lafortune_fit.h"
#include "toile/processing/reflectance/photometric.h"

namespace toile::processing {

struct ReflectanceOptions {
  bool shadow_rejection = true;  // false: shadowed and occluded samples are fitted too
  int holdout = 0;  // > 0: every holdout-th lamp position is left out of the fit and scored
  double max_signal_fraction = 0.92;  // of the full scale: brighter pixels are saturated
  double min_signal_dn = 2;           // linear DN above the ambient: darker is too dark
  double min_cos = 0.05;              // light or view this close to grazing the texel: dropped
  double image_margin_px = 1;         // samples this close to the image's edge are dropped
  // A sample's footprint in the photo, a Gaussian of this sigma (px): bilinear interpolation
  // between pixels that integrate their area (add the lens's blur). Its normal is the texels'
  // normals averaged over it. 0: the texel's own normal.
  double footprint_px = 0.5;
  // A texel's shadow ray to a lamp also serves its neighbours' footprints (one ray a texel and
  // lamp, not five; the same decisions). false: each texel traces its footprint's rays itself,
  // the baseline that bench_daemon times it against.
  bool share_footprint_rays = true;
  int max_sample_memory_mb = 1024;  // the samples of one band of texels
  int shadowed_texel_lights = 8;    // a texel the relief shadows this often is behind a stroke
  LafortuneFitOptions fit;
  PhotometricNormalOptions normals;  // each fitted texel's photometric normal (photometric.h)

  template <typename V>
  void Fields(V& v) {
    v("shadow_rejection", shadow_rejection);
    v("holdout", holdout);
    v("max_signal_fraction", max_signal_fraction);
    v("min_signal_dn", min_signal_dn);
    v("min_cos", min_cos);
    v("image_margin_px", image_margin_px);
    v("footprint_px", footprint_px);
    v("share_footprint_rays", share_footprint_rays);
    v("max_sample_memory_mb", max_sample_memory_mb);
    v("shadowed_texel_lights", shadowed_texel_lights);
    v("fit", fit);
    v("normals", normals);
  }
  Status Validate() const;
};

// A reflectance scan and where its camera stood.
struct ReflectanceView {
  const Recording* recording = nullptr;
  Rigid3<frame::View, frame::Camera> view_from_camera;  // identity: the geometry scan's camera
};

// Why a sample was not fitted.
enum class SampleStatus : uint8_t {
  kOk = 0,
  kShadowed,        // the relief stands between the texel and the lamp
  kOccluded,        // the relief stands between the texel and the camera
  kOutside,         // projects outside the image
  kGrazing,         // light or view below min_cos over the texel's plane
  kSaturated,       // every exposure saturated in some colour
  kDark,            // below min_signal_dn in every colour
  kMixed,           // its footprint reaches past the canvas's edge: the pixel sees the frame too
  kPartlyShadowed,  // lit at the texel, the lamp hidden from part of its footprint
  kCount
};

}  // namespace toile::processing

template <>
struct toile::EnumNames<toile::processing::SampleStatus> {
  using S = toile::processing::SampleStatus;
  static constexpr std::pair<S, std::string_view> kValues[] = {
      {S::kOk, "ok"},
      {S::kShadowed, "shadowed"},
      {S::kOccluded, "occluded"},
      {S::kOutside, "outside"},
      {S::kGrazing, "grazing"},
      {S::kSaturated, "saturated"},
      {S::kDark, "dark"},
      {S::kMixed, "mixed"},
      {S::kPartlyShadowed, "partly_shadowed"}};
};

namespace toile::processing {

// One held-out lamp position's score: where it stood, seen from the canvas's centre (degrees; the
// elevation above the canvas's plane, the azimuth from its u axis), and its PSNR as
// ReflectanceReport::holdout_psnr_db's (0 where no sample was scored: a lamp that the frame
// hides from the whole canvas).
struct HeldOutLight {
  int light = 0;
  double elevation_deg = 0, azimuth_deg = 0, psnr_db = 0;
  size_t samples = 0;

  nlohmann::json ToJson() const;  // reflectance.json's `holdout_lights` entry
};

struct ReflectanceReport {
  int views = 0, lights = 0, held_out_lights = 0;
  size_t texels = 0, fitted = 0, too_few = 0;
  size_t photometric_normals = 0;  // of the fitted: with a photometric normal
  size_t fitted_second_class = 0;  // of the fitted: too few samples but for mixed, partly shadowed
  size_t samples[size_t(SampleStatus::kCount)] = {};  // over every texel and light
  size_t ambient_frames = 0;  // 0: no ambient frame in the scans (stray light not removed)
  // Held-out lamp positions rendered from the fit against their captures (image values: the
  // longest exposure's scale, clipped to [0, 1]), over the samples neither shadowed nor
  // occluded: all of them, and those of the texels that the relief shadows from
  // shadowed_texel_lights lamp positions at least (behind the strokes).
  double holdout_psnr_db = 0, holdout_psnr_shadowed_texels_db = 0;
  size_t holdout_samples = 0, holdout_shadowed_texel_samples = 0;
  std::vector<HeldOutLight> holdout_lights;
  double rms_median = 0;  // the texels' fit RMS (1/sr), median
  int bands = 0;
  double sample_seconds = 0, fit_seconds = 0;
};

// On the heightfield's grid.
struct ReflectanceMaps {
  Image<float> rho_d;     // R, G, B (1/sr)
  Image<float> rho_s;     // R, G, B
  Image<float> lobe;      // Cx, Cy, Cz (= 1, the gauge), k
  Image<float> residual;  // the fit's RMS (1/sr); NaN where not fitted
  Image<float> samples;   // valid (sample, colour) values fitted
  // The held-out lights' RMS error per texel (image values, as holdout_psnr_db); NaN where none.
  Image<float> holdout_rms;
  Image<uint8_t> fitted;  // 255 fitted; 0 no texel or too few samples
  // Per texel, the lamp positions of the fit that the canvas's own relief shadows (the frame's
  // shadows not counted): behind the strokes, where shadow rejection matters.
  Image<uint8_t> shadowed;
  // Per texel, its photometric normal from the samples of the fit (canvas frame, 3 channels);
  // NaN where it has none.
  Image<float> normal;

  // w x h texels, nothing fitted.
  static ReflectanceMaps Empty(int w, int h);
};

struct ReflectanceResult {
  ReflectanceMaps maps;
  ReflectanceReport report;
};

// `calibration` needs the camera, the arm and the radiometry; `surroundings` may be null (then
// the frame casts no shadow). `progress(done, total)` per photo read; a stop requested through
// `stop` ends the fit with kCancelled.
Result<ReflectanceResult> FitReflectance(const std::vector<ReflectanceView>& views,
                                         const Heightfield& heightfield,
                                         const Heightfield* surroundings,
                                         const RigCalibration& calibration,
                                         const ReflectanceOptions& options,
                                         const std::function<void(int, int)>& progress = {},
                                         std::stop_token stop = {});

// A reflectance directory (docs/reflectance.md): the maps on the heightfield's grid, the fit's
// figures of merit and the report. The simulator's ground truth holds the first three too.
struct ReflectanceDirectory {
  static constexpr const char* kRhoD = "rho_d.exr";       // R, G, B
  static constexpr const char* kRhoS = "rho_s.exr";       // R, G, B
  static constexpr const char* kLobe = "lobe.exr";        // Cx, Cy, Cz, k
  static constexpr const char* kFit = "fit.exr";          // residual, samples, fitted, holdout_rms
  static constexpr const char* kNormals = "normals.exr";  // nx, ny, nz: photometric normals
  static constexpr const char* kReport = "reflectance.json";
};

// rho_d.exr, rho_s.exr (R, G, B), lobe.exr (Cx, Cy, Cz, k), fit.exr (residual, samples,
// fitted) and normals.exr (nx, ny, nz: the photometric normals) into `directory` (made if
// missing).
Status WriteReflectanceMaps(const std::filesystem::path& directory, const ReflectanceMaps& maps);
// rho_d, rho_s and lobe back, with `fitted` from fit.exr — every texel fitted where there is no
// fit.exr (the simulator's ground truth has the same three files), the photometric normals
// from normals.exr where there is one; the other maps are empty.
Result<ReflectanceMaps> ReadReflectanceMaps(const std::filesystem::path& directory);
// The maps and reflectance.json (the report and the options).
Status WriteReflectance(const std::filesystem::path& directory, const ReflectanceResult& result,
                        const ReflectanceOptions& options);
// rho_d.png (the albedo, sRGB), rho_s.png, k.png (log scale), residual.png, samples.png and,
// with held-out lights, holdout.png (white at 0.1 of the full scale).
// Which way the maps' rows run: canvas texels (row 0 at the bottom, v up) or image pixels (row 0
// at the top, an RTI capture's maps). The pictures are drawn upright either way.
enum class MapRows { kUp, kDown };
Status WriteReflectanceFigures(const std::filesystem::path& directory, const ReflectanceMaps& maps,
                               MapRows rows = MapRows::kUp);

}  // namespace toile::processing
