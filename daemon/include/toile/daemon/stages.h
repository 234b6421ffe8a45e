// The processing chain's stages, each from its inputs on disk to its products on disk: the toile
// commands (decode, heightfield, fit, copy) and toiled's processing jobs run the same code.
//
//   recording --decode--> map.exr --heightfield--> heightfield/
//   heightfield/ --fuse (+ recording: photometric normals)--> fused/ (a heightfield directory)
//   fused/ --fit (+ recording)--> reflectance/
//   fused/ + reflectance/ --copy--> copy/ (the digital copy, docs/digital-copy.md)
#pragma once

#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <stop_token>
#include <string>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/geometry.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/processing/heightfield/fusion.h"
#include "toile/processing/heightfield/relief.h"
#include "toile/processing/reflectance/reflectance.h"
#include "toile/processing/structured_light/scan_decode.h"

namespace toile::daemon {

// How a stage reports its progress, and how it is asked to stop (it returns kCancelled).
struct StageControl {
  std::function<void(int, int)> progress;  // (done, total) in the stage's own units
  std::stop_token stop;
};

// --- decode: a recorded geometry scan -> a 3D map
struct DecodeOutputs {
  std::filesystem::path map;      // OpenEXR (X, Y, Z, confidence, valid)
  std::filesystem::path ply;      // the valid points as binary PLY; empty: none
  std::filesystem::path figures;  // PNG pictures; empty: none
};
struct DecodeSummary {
  int exposures = 0;
  double valid_fraction = 0;  // of the camera's pixels
};
Result<DecodeSummary> RunDecodeStage(const std::filesystem::path& recording,
                                     const RigCalibration& calibration,
                                     const processing::StructuredLightOptions& options,
                                     const DecodeOutputs& outputs,
                                     const StageControl& control = {});

// --- heightfield: a 3D map -> heightfield.exr, surroundings.exr, relief.json, canvas_mask.png
struct HeightfieldOptions {
  processing::CanvasOptions canvas;
  processing::ReliefOptions relief;
  template <typename V>
  void Fields(V& v) {
    v("canvas", canvas);
    v("relief", relief);
  }
  Status Validate() const;
};
struct HeightfieldSummary {
  int width = 0, height = 0;
  double pitch_mm = 0, max_height_mm = 0, bump_plane_mm = 0;
  size_t boxes = 0;
  std::vector<std::pair<int, size_t>> boxes_by_cell;  // n = 5, 10, 20, 50, 100 -> boxes
  std::array<double, 2> size_mm{0, 0};                // the canvas's extent
  std::vector<std::string> warnings;                  // e.g. a canvas larger than expected
};
Result<HeightfieldSummary> RunHeightfieldStage(const std::filesystem::path& map,
                                               const HeightfieldOptions& options,
                                               const std::filesystem::path& out,
                                               const std::filesystem::path& figures = {});

// --- fit: reflectance scans + the heightfield directory -> rho_d, rho_s, lobe, fit (EXR)
struct FitInputs {
  std::filesystem::path recording;  // from the geometry scan's viewpoint
  std::vector<std::pair<std::filesystem::path, Rigid3<frame::View, frame::Camera>>> views;
  std::filesystem::path heightfield;  // the heightfield stage's directory
};
Result<processing::ReflectanceReport> RunFitStage(const FitInputs& inputs,
                                                  const RigCalibration& calibration,
                                                  const processing::ReflectanceOptions& options,
                                                  const std::filesystem::path& out,
                                                  const std::filesystem::path& figures = {},
                                                  const StageControl& control = {});

// --- fuse: a first fit's photometric normals and the heightfield's positions -> the fused
// heightfield, a heightfield directory (heightfield.exr, surroundings.exr) with the photometric
// normals (photometric_normals.exr) and fusion.json. The first fit holds out what `options`
// holds out, so that the held-out lights score a copy that never saw them.
struct FuseSummary {
  processing::FusionReport fusion;
  size_t photometric_normals = 0;  // texels with one, of the first fit's fitted texels
  // The first fit's held-out PSNR: the reflectance on the structured light's heights alone.
  double first_fit_holdout_psnr_db = 0;
};
Result<FuseSummary> RunFuseStage(const FitInputs& inputs, const RigCalibration& calibration,
                                 const processing::ReflectanceOptions& reflectance,
                                 const processing::FusionOptions& fusion,
                                 const std::filesystem::path& out,
                                 const std::filesystem::path& figures = {},
                                 const StageControl& control = {});

// --- copy: heights, normals and the fitted reflectance -> the digital copy
struct CopySummary {
  int width = 0, height = 0;
  size_t boxes = 0;
  double bump_plane_mm = 0;
  processing::CopyWriteReport written;
};
// `sources` holds the heights and normals (and their pitch); the reflectance is read from
// `reflectance` (the fit stage's directory, or a simulated truth).
Result<CopySummary> RunCopyStage(processing::CopySources sources,
                                 const std::filesystem::path& reflectance,
                                 const std::filesystem::path& out);
// The heightfield stage's directory as copy sources (the images live in `storage`).
Result<processing::CopySources> CopySourcesFromHeightfield(const std::filesystem::path& directory,
                                                           processing::Heightfield& storage);
// The simulator's ground truth (toile sim generate, or a session's truth/) as copy sources: its
// heights and normals (they live in `storage`); RunCopyStage reads its reflectance from there too.
Result<processing::CopySources> CopySourcesFromTruth(const std::filesystem::path& directory,
                                                     processing::Heightfield& storage);

}  // namespace toile::daemon
