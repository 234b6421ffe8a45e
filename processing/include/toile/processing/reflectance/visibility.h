// Shadow and occlusion rays against the measured relief, with Embree: the canvas's heightfield
// and, around it, the surroundings (the frame and the wall: a coarser heightfield of the whole
// 3D map, docs/heightfield.md), both as triangle meshes in the canvas frame (mm). Holes are
// filled from their neighbours (what the camera did not see stands at least as high as what
// it saw beside it); the surroundings give way to the canvas where the canvas was measured.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>

#include "toile/processing/heightfield/heightfield.h"

namespace toile::processing {

class Occluders {
 public:
  // `surroundings` may be null (then only the canvas casts shadows). Errors: Embree failed.
  static Result<Occluders> Build(const Heightfield& canvas, const Heightfield* surroundings);
  Occluders(Occluders&&) noexcept;
  Occluders& operator=(Occluders&&) noexcept;
  ~Occluders();

  // Whether the segment from `from` (a point on the relief) to `to` meets the relief. The
  // segment starts `clearance_mm` away from `from`, so that a point does not shadow itself.
  // `canvas_only`: only the canvas's own relief counts (a shadow of the paint, not the frame's).
  bool Occluded(const Eigen::Vector3f& from, const Eigen::Vector3f& to,
                bool canvas_only = false) const;
  // The same for many points towards one `to` (a lamp), traced as coherent packets of rays.
  void OccludedToward(std::span<const Eigen::Vector3f> from, const Eigen::Vector3f& to,
                      bool canvas_only, std::span<uint8_t> hidden) const;
  size_t triangles() const;
  bool has_surroundings() const;

  static constexpr float kClearanceMm = 0.02f;

 private:
  struct Impl;
  explicit Occluders(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace toile::processing
