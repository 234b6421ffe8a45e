// Photometric normals (the reflectance photos' own measure of the surface's orientation, for the
// fusion with the structured light's positions, heightfield/fusion.h): per texel, Lambert's law
// D_i = a (n . l_i) over its lamp positions, l_i the direction to the near-point lamp from the
// texel itself, D_i the sample's diffuse shading (its radiance over the lamp's irradiance at
// normal incidence, the fitted Lafortune lobe subtracted). Robust least squares (Huber, by
// reweighting) for g = a n; the samples that the lobe dominates (a highlight whose shape the fit
// may have wrong) are left out. Shadowed samples are rejected before (reflectance.h).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>

#include "toile/core/validate.h"

namespace toile::processing {

struct PhotometricNormalOptions {
  int min_samples = 6;                 // fewer usable lamp positions: no photometric normal
  int robust_rounds = 4;               // reweighting rounds (1: plain least squares)
  double loss_scale = 0.05;            // Huber's scale, relative to the texel's albedo a
  double max_specular_fraction = 0.3;  // a sample whose lobe is more of its value: left out
  // The lamp directions must span the hemisphere: the smallest singular value of the design
  // (sum of l l^T over the samples, normalised by their count) at least this.
  double min_conditioning = 0.02;

  template <typename V>
  void Fields(V& v) {
    v("min_samples", min_samples);
    v("robust_rounds", robust_rounds);
    v("loss_scale", loss_scale);
    v("max_specular_fraction", max_specular_fraction);
    v("min_conditioning", min_conditioning);
  }
  Status Validate() const;
};

// One texel's samples: the unit direction to the lamp (any frame, the normal comes back in it)
// and the diffuse shading, with the fraction of the sample's value that the lobe explains.
struct ShadingSamples {
  std::span<const Eigen::Vector3f> to_lamp;
  std::span<const float> shading;
  std::span<const float> specular_fraction;  // empty: none (every sample diffuse)
};

struct PhotometricNormal {
  Eigen::Vector3f normal;  // unit, in the frame of the samples' directions
  float albedo = 0;        // a, in the shading's unit
  int samples = 0;         // used in the last round
};

// std::nullopt where too few samples remain or their lamps do not span the hemisphere.
std::optional<PhotometricNormal> EstimatePhotometricNormal(const ShadingSamples& samples,
                                                           const PhotometricNormalOptions& options);

}  // namespace toile::processing
