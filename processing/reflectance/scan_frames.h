// Reading a reflectance scan (internal to processing/reflectance): its lamp positions with their
// exposures and ambient frames, its frames as float, and one colour's radiance at a pixel
// position with the exposures merged. Shared by the fit and the RTI export.
#pragma once

#include <map>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/image.h"
#include "toile/core/recording.h"

namespace toile::processing {

struct ScanExposure {
  const EventDoc* event = nullptr;
  double exposure_us = 0;
  int index = 0;  // exposure_index: the ambient frame of the same exposure
};

struct ScanLight {
  int light_index = 0;
  std::vector<ScanExposure> exposures;  // longest first
  Point3<frame::Camera> lamp;           // from the arm's calibration
  double setting = 1;                   // the lamp's
};

struct ScanLights {
  std::vector<ScanLight> lights;           // by light index
  std::map<int, const EventDoc*> ambient;  // by exposure index
  double longest_exposure_us = 0;
};

// Errors name the recording: no lamp frames, an event without its light, arm or exposure.
// `calibration` needs the arm.
Result<ScanLights> ReadScanLights(const Recording& recording, const RigCalibration& calibration);

struct ScanFrame {
  Image<float> pixels;
  ColourLayout layout = ColourLayout::kGrey;
};

// A frame as float; an error when it is not the calibrated camera's size.
Result<ScanFrame> LoadScanFrame(const Recording& recording, const EventDoc& event,
                                const PinholeIntrinsics& camera);

// Raw value of colour c (0 R, 1 G, 2 B) at pixel position (x, y), bilinear on that colour's
// own pixels; `peak` gets the brightest raw value among the taps.
float ColourSample(const Image<float>& frame, ColourLayout layout, int c, double x, double y,
                   float& peak);

struct MergedColour {
  float radiance = 0;      // linear DN per microsecond, the ambient removed
  bool saturated = false;  // every exposure saturated (radiance invalid)
  bool dark = false;       // below min_signal_dn (radiance invalid)
};

// The longest exposure of `frames` (one per light.exposures) unsaturated at (x, y), linearised,
// less the ambient frame of its exposure (when `ambient` has it).
MergedColour MergeColour(const ScanLight& light, const std::vector<ScanFrame>& frames,
                         const std::map<int, ScanFrame>& ambient, const LinearResponse& linear,
                         float saturation_dn, double min_signal_dn, int c, double x, double y);

}  // namespace toile::processing
