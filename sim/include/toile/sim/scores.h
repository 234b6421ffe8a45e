// How a measured 3D map scores against the simulator's truth: its points' errors, the similarity
// that a calibration's small errors make of the whole scan, and its normals.
#pragma once

#include <Eigen/Core>
#include <cstddef>

#include "toile/core/error.h"
#include "toile/core/image.h"
#include "toile/sim/capture.h"

namespace toile::sim {

// A 3D map (`xyz`, 3 channels, camera frame, and `valid`) against the truth, over the canvas
// pixels the projector reaches (no decoder can measure the others), two ways:
// - along the ray (rms_um ...): each valid point's distance to the true point on its pixel's
//   centre ray;
// - to the surface (surface_*): its distance to the nearest point of the true surface, the mesh
//   of the true points within two pixels of its own. This is the form error of VDI/VDE 2634 and
//   of the multi-view benchmarks. Along the ray, a pixel astride a cliff that sees mostly the
//   cliff's other side counts the cliff's whole height, although its point lies on the wall
//   within its own footprint; on a slope the ray's error is the surface's over the cosine.
// `flags` (optional: the decoder's DecodeFlag bits) counts why the invalid ones were refused.
struct MapScore {
  size_t canvas = 0, valid = 0, unlit = 0;  // unlit: canvas pixels in the projector's shadow
  size_t refused[8] = {};  // invalid canvas pixels by flag bit (a pixel may count twice)
  double rms_um = 0, median_um = 0, p90_um = 0, p99_um = 0;
  double surface_rms_um = 0, surface_median_um = 0, surface_p99_um = 0;
  double valid_fraction() const { return canvas ? double(valid) / double(canvas) : 0; }
};
MapScore ScoreMap(const Image<float>& xyz, const Image<uint8_t>& valid, const TruePoints& truth,
                  const Image<uint8_t>* flags = nullptr);

// A canvas mask (255: canvas) against the truth's surface codes, pixel for pixel: what it keeps
// of the frame or the wall, and of that what lies more than one camera pixel beyond the true
// canvas edge (none of its 8 neighbours is canvas: issue 24's goal, since a pixel astride the
// edge sees both, and its centre ray may meet the frame's foot while its decoded point is the
// canvas's).
struct MaskScore {
  size_t kept = 0;                // mask pixels
  size_t frame_or_wall_kept = 0;  // mask pixels whose centre ray meets the frame or the wall
  size_t kept_beyond_edge = 0;    // of those, the ones with no canvas pixel among 8 neighbours
};
// An error where their sizes differ.
Result<MaskScore> ScoreCanvasMask(const Image<uint8_t>& mask, const Image<uint8_t>& surface);

// The similarity (rotation, translation, scale) that best takes a map's points onto the true
// points of their pixels, over the pixels ScoreMap scores (Umeyama's least squares, refitted
// without the points beyond 5 x the median distance): a calibration's small errors move and
// scale a whole scan, which is the map's absolute accuracy (its size and place), not its form.
// ScoreMap of the aligned map is the form's error: the relief's.
struct MapAlignment {
  Image<float> xyz;  // the map's points, aligned
  // The similarity itself, from the map's camera frame to the truth's (homogeneous).
  Eigen::Matrix4d truth_from_map = Eigen::Matrix4d::Identity();
  double scale_ppm = 0, translation_um = 0, rotation_deg = 0;
  size_t points = 0;  // fitted over
};
MapAlignment AlignMapToTruth(const Image<float>& xyz, const Image<uint8_t>& valid,
                             const TruePoints& truth);

// A 3D map's normals against the truth's, both from their points' neighbours on the camera grid
// ((x+1) - (x-1) crossed with (y+1) - (y-1)), over the canvas pixels where both hold all four
// neighbours: normals at the camera's own sampling, whatever grid the product has.
struct NormalScore {
  size_t pixels = 0;
  double rms_deg = 0, median_deg = 0, p90_deg = 0, p99_deg = 0;
};
NormalScore ScoreMapNormals(const Image<float>& xyz, const Image<uint8_t>& valid,
                            const TruePoints& truth);
// Each pixel's angle (degrees) that ScoreMapNormals summarises; NaN where it is not scored.
Image<float> MapNormalErrors(const Image<float>& xyz, const Image<uint8_t>& valid,
                             const TruePoints& truth);

}  // namespace toile::sim
