// The radiometric calibration from a white diffuse target of known albedo: the camera's response
// from an exposure series (a gamma fitted; 1 for a raw sensor), then the lamp's output per colour
// and its falloff off its axis from the target under every lamp position of the plan, with the
// target's plane from the structured light and the lamp's position from the arm's calibration.
#pragma once

#include <filesystem>
#include <functional>

#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/core/validate.h"
#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::calibration {

struct RadiometryOptions {
  int sample_block_px = 4;   // the target is sampled in blocks this wide (even: whole quads)
  int target_margin_px = 6;  // samples keep this far from the target's edge
  double min_signal_fraction = 0.03;   // of the range above dark: darker samples are left out
  double max_signal_fraction = 0.9;    // brighter ones too (near saturation)
  double max_plane_residual_mm = 0.3;  // decoded points off the target's plane are not the target
  double min_axis_spread = 0.004;      // of log cos(alpha): below, the falloff is not fitted
  double max_rms_percent = 3;          // a worse fit of the lamp model: an error
  processing::DecodeOptions decode;
  processing::TriangulationOptions triangulation;

  template <typename V>
  void Fields(V& v) {
    v("sample_block_px", sample_block_px);
    v("target_margin_px", target_margin_px);
    v("min_signal_fraction", min_signal_fraction);
    v("max_signal_fraction", max_signal_fraction);
    v("max_plane_residual_mm", max_plane_residual_mm);
    v("min_axis_spread", min_axis_spread);
    v("max_rms_percent", max_rms_percent);
    v("decode", decode);
    v("triangulation", triangulation);
  }
  Status Validate() const;
};

struct RadiometryResult {
  RadiometricCalibration radiometry;
  Image<uint8_t> target;      // the target's pixels used (255)
  Image<float> zenith_ratio;  // measured over modelled, lamp at the plan's highest position
  std::vector<double> lamp_rms_percent;  // per plan position
};

// Needs the camera, the projector and the arm in `calibration`. Errors say what to capture or
// calibrate again. `progress(done, total)` is called per frame read.
Result<RadiometryResult> CalibrateRadiometry(const Recording& recording,
                                             const RigCalibration& calibration,
                                             const RadiometryOptions& options,
                                             const std::function<void(int, int)>& progress = {});

// `radiometry_target.png` (the target's samples) and `radiometry_ratio.png` (measured over
// modelled under the highest lamp: grey 1, +/-5 % to white/black).
Status WriteRadiometryFigures(const std::filesystem::path& directory,
                              const RadiometryResult& result);

}  // namespace toile::calibration
