// Decoding of structured-light captures: per exposure, each Gray bit from pattern vs inverse,
// validity from the white-black contrast, the bit margins and the phase modulation, the phase
// unwrapped by the Gray code with period-edge errors corrected -> a sub-pixel projector column
// and row per camera pixel; then the merge of an exposure bracket, keeping per pixel the
// unsaturated exposure with the best modulation.
#pragma once

#include <span>
#include <vector>

#include "toile/core/image.h"
#include "toile/processing/structured_light/patterns.h"

namespace toile::processing {

struct DecodeOptions {
  // white - black, as a fraction of the frames' full scale: 25 DN at 12 bits, 2 at 8 (a threshold
  // in DN would refuse an 8-bit camera's dark paint that a 12-bit one measures).
  double min_contrast_fraction = 0.0061;
  double min_bit_margin = 0.1;   // |pattern - inverse| as a fraction of white - black
  double min_modulation = 0.15;  // phase amplitude as a fraction of (white - black) / 2
  double max_phase_gray_disagreement_px = 1.5;  // |phase - Gray| after the period correction
  double saturation_fraction =
      0.98;  // a value at or above this fraction of full scale is saturated
  // A Bayer camera's frames read by each pixel's own sample (the colour its filter passes);
  // false: by the mean of the demosaicked colours, two of them interpolated across the stripes.
  bool bayer_samples = true;
  // A pixel whose white frame saturates (a varnish's highlight of the projector) is decoded from
  // its phase frames that do not saturate, where at least this fraction of them, and 3, are left
  // (3 of 8 by default: the sinusoid's offset, amplitude and phase); 1: every saturated pixel is
  // refused.
  double min_unclipped_phase_fraction = 0.375;

  template <typename V>
  void Fields(V& v) {
    v("min_contrast_fraction", min_contrast_fraction);
    v("min_bit_margin", min_bit_margin);
    v("min_modulation", min_modulation);
    v("max_phase_gray_disagreement_px", max_phase_gray_disagreement_px);
    v("saturation_fraction", saturation_fraction);
    v("bayer_samples", bayer_samples);
    v("min_unclipped_phase_fraction", min_unclipped_phase_fraction);
  }
  Status Validate() const;
};

// Why a pixel is invalid: one bit per failed test; 0 is valid.
enum DecodeFlag : uint8_t {
  kDecodeValid = 0,
  kDecodeSaturated = 1,
  kDecodeLowContrast = 2,
  kDecodeAmbiguousBit = 4,
  kDecodeLowModulation = 8,
  kDecodePhaseMismatch = 16,
  kDecodeOutOfRange = 32,
  kDecodeBitMismatch = 64,  // a Gray bit contradicts the phase away from its stripe edge
};

// Projector coordinates per camera pixel.
struct ProjectorCoordinates {
  Image<float> column;       // sub-pixel projector column; NaN where invalid or not coded
  Image<float> row;          // sub-pixel projector row
  Image<float> gray_column;  // the whole-pixel column from the Gray code alone; -1 where invalid
  Image<float> gray_row;
  Image<float> modulation;  // the weaker axis' phase amplitude in DN (the merge's criterion)
  Image<uint8_t> flags;     // DecodeFlag bits
  int exposure_index = 0;
  Image<uint8_t> exposure;  // for a merged map: which exposure each pixel came from

  // Every pixel undecoded (NaN coordinates, -1 Gray values, no flags yet).
  static ProjectorCoordinates Empty(int width, int height);
  // Makes this Empty(width, height), keeping the images' storage when the size matches.
  void Reset(int width, int height);
  // The same without filling, for a writer that sets every pixel of every plane.
  void Reset(int width, int height, bool fill);
  int width() const { return flags.width(); }
  int height() const { return flags.height(); }
  bool valid(int x, int y) const { return flags(x, y) == kDecodeValid; }
  double ValidFraction(ConstImageView<uint8_t> mask = {}) const;
};

// One exposure: `frames[i]` is the capture of pattern i of `descriptor`, all of one size and
// depth (u8 or u16; RGB is averaged), `bit_depth` significant bits. Errors name the frame.
Result<ProjectorCoordinates> DecodeExposure(const PatternDescriptor& descriptor,
                                            std::span<const AnyImage* const> frames, int bit_depth,
                                            const DecodeOptions& options);
// The same into `out`, reusing its images when they have the size already (a stream of
// exposures decodes without allocating, and without touching fresh memory).
Status DecodeExposureInto(const PatternDescriptor& descriptor,
                          std::span<const AnyImage* const> frames, int bit_depth,
                          const DecodeOptions& options, ProjectorCoordinates& out);

// For each pixel of row `y`, which exposure the merge keeps: the valid one with the best
// modulation, else the best-modulated attempt. At most 256 exposures, all of one size.
void ChooseExposures(std::span<const ProjectorCoordinates> exposures, int y, int* chosen);

// Per pixel, the valid exposure with the best modulation; the flags of the best-modulated
// attempt where none is valid.
Result<ProjectorCoordinates> MergeExposures(std::span<const ProjectorCoordinates> exposures);
// The same into `out`, reusing its images when they have the size already.
Status MergeExposuresInto(std::span<const ProjectorCoordinates> exposures,
                          ProjectorCoordinates& out);

}  // namespace toile::processing
