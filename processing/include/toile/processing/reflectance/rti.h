// The RTI community's captures (`../shared/reference/reflectance.md`): the `.lp` light file (line
// 1 the image count N, then N lines `<image> <x> <y> <z>`, the unit direction from the image's
// centre towards the light, x right, y up the image, z out of the surface), read and written;
// an RTI capture fitted without a heightfield (per-pixel normals by robust photometric stereo,
// shadows and highlights left out, then the Lafortune model in that local frame) beside the
// community's baselines on the same held-out lights (rti_bases.h: PTM, kept as ptm.exr, HSH 2-4
// and RBF); and a recorded reflectance scan exported as an RTI capture.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/recording.h"
#include "toile/processing/heightfield/heightfield.h"
#include "toile/processing/reflectance/lafortune_fit.h"
#include "toile/processing/reflectance/reflectance.h"

namespace toile::processing {

struct LightFile {
  std::filesystem::path path;                 // the .lp file
  std::vector<std::filesystem::path> images;  // as found: beside the .lp when its path is not
  std::vector<Eigen::Vector3d> directions;    // unit
};

// Errors name the file and the line: a count that is not the number of lines, a direction
// that is not a number or of length < 1e-4, an image that is missing (looked for as written,
// relative to the .lp's folder, then by its file name beside the .lp).
Result<LightFile> ReadLightFile(const std::filesystem::path& path);
Status WriteLightFile(const std::filesystem::path& path, const LightFile& lights);

struct RtiOptions {
  int holdout = 8;  // every holdout-th light left out of both fits and scored; 0: none
  // Photometric stereo: the darkest and the brightest fractions of each pixel's lights are left
  // out (shadows, highlights), then Huber's reweighting.
  double shadow_fraction = 0.25;
  double highlight_fraction = 0.1;
  double min_cos = 0.05;
  LafortuneFitOptions fit;

  template <typename V>
  void Fields(V& v) {
    v("holdout", holdout);
    v("shadow_fraction", shadow_fraction);
    v("highlight_fraction", highlight_fraction);
    v("min_cos", min_cos);
    v("fit", fit);
  }
  Status Validate() const;
};

// A baseline's score on the held-out lights.
struct RtiBaseline {
  std::string name, variant;  // as RtiBasis
  int coefficients = 0;       // per pixel and colour
  double psnr_db = 0;
};

struct RtiResult {
  // Per pixel (rows down the image); `shadowed` unused; `normal` the photometric normals (unit,
  // z > 0, x right, y up the image).
  ReflectanceMaps maps;
  Image<float> ptm;  // 18 channels: per colour the 6 PTM coefficients
  int lights = 0, held_out = 0;
  bool srgb = false;  // 8-bit images: decoded from sRGB for the Lafortune fit
  // Held-out lights, both models rendered against the images (values in [0, 1] as stored).
  double lafortune_psnr_db = 0, ptm_psnr_db = 0;
  std::vector<RtiBaseline> baselines;  // PTM, HSH2-4, RBF (its best width), on the same lights
};

// `progress(done, total)` per image read, then per pixel row fitted (total: images + rows; called
// from worker threads during the fit).
Result<RtiResult> FitRti(const LightFile& lights, const RtiOptions& options,
                         const std::function<void(int, int)>& progress = {});

// normals.exr (nx, ny, nz) and normals.png, the Lafortune maps as WriteReflectance writes them,
// ptm.exr and rti.json (the PSNRs) into `directory`.
Status WriteRti(const std::filesystem::path& directory, const RtiResult& result,
                const RtiOptions& options);

// A reflectance scan as an RTI capture in `directory`: one 8-bit sRGB PNG per lamp position
// (its exposures merged, the ambient subtracted, one scale for all) and `<name>.lp`, the
// directions from the canvas's centre (the heightfield's frame: x right, y up) to the lamps.
Result<LightFile> ExportRti(const Recording& recording, const Heightfield& heightfield,
                            const RigCalibration& calibration,
                            const std::filesystem::path& directory,
                            const std::function<void(int, int)>& progress = {});

}  // namespace toile::processing
