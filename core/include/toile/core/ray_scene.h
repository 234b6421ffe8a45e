// One Embree scene for the three places that trace rays (the simulator's captures, the
// reflectance fit's shadow rays, the CPU renderer): the device's and the scene's lifetime and
// errors, the geometries Toile builds (a grid of heights as one quad a cell, the same grid as
// triangles, a quad, a sphere) and the occlusion of a segment. Where a caller needs ray packets
// or hit records it calls Embree on scene() itself.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string_view>

#include "toile/core/error.h"

typedef struct RTCSceneTy* RTCScene;

namespace toile {

class RayScene {
 public:
  struct Options {
    bool high_quality = false;  // a slower build for faster traversal (a scene traced for long)
    // Watertight: a ray through the shared edge or diagonal of two quads hits one of them.
    bool robust = true;
  };
  static constexpr unsigned kAllMasks = 0xFFFFFFFFu;
  // Grid vertex (i, j); called from several threads at once.
  using GridPoint = std::function<Eigen::Vector3f(int i, int j)>;

  static Result<RayScene> Create(Options options);
  RayScene(RayScene&&) noexcept;
  RayScene& operator=(RayScene&&) noexcept;
  ~RayScene();

  // w x h vertices, one quad a cell (w, h >= 2); returns the geometry's id.
  unsigned AttachGrid(int w, int h, const GridPoint& point, unsigned mask = kAllMasks);
  // The same vertices joined by `triangles` (three indices into the row-major grid each).
  Result<unsigned> AttachGridTriangles(int w, int h, const GridPoint& point,
                                       std::span<const uint32_t> triangles);
  unsigned AttachQuad(const std::array<Eigen::Vector3d, 4>& corners);
  void SetQuad(unsigned id, const std::array<Eigen::Vector3d, 4>& corners);
  unsigned AttachSphere(const Eigen::Vector3f& centre, float radius);
  void MoveSphere(unsigned id, const Eigen::Vector3f& centre, float radius);
  void Enable(unsigned id, bool enabled);

  // Builds what was attached or changed; `what` names the scene in the error.
  Status Commit(std::string_view what);

  // Whether anything of `mask` lies on the segment from `from` (beyond `clearance` of it) to
  // `to` (short of it by 1e-5 of the length); nothing where the segment is no longer than the
  // clearance. Thread-safe once committed.
  bool Occluded(const Eigen::Vector3f& from, const Eigen::Vector3f& to, float clearance,
                unsigned mask = kAllMasks) const;

  // The same for many segments that end at one point (a lamp), traced as coherent packets of
  // 8: hidden[n] is Occluded(from[n], to, clearance, mask). Thread-safe once committed.
  void OccludedToward(std::span<const Eigen::Vector3f> from, const Eigen::Vector3f& to,
                      float clearance, unsigned mask, std::span<uint8_t> hidden) const;

  RTCScene scene() const;

 private:
  struct Impl;
  explicit RayScene(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace toile
