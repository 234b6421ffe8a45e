// The capture renderer's state, shared by its parts: the scene (capture_scene.cc), the
// shading of camera samples (capture_shading.cc) and the truth (capture_truth.cc). Private to
// the simulator.
#pragma once

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/lafortune.h"
#include "toile/core/log.h"
#include "toile/core/ray_scene.h"
#include "toile/drivers/camera.h"
#include "toile/sim/capture.h"
#include "toile/sim/random.h"

namespace toile::sim {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kMm2ToM2 = 1e-6;  // irradiance = I / d^2 with d in metres
inline constexpr float kRayEpsilonMm = 1e-3f;

enum class Surface { kPainting, kWall, kBoard, kSphere, kWhiteTarget, kArtefact };

struct CaptureRenderer::Impl {
  SimRigOptions rig;
  std::shared_ptr<const Painting> painting;
  PinholeCamera<frame::Camera> camera;
  PinholeCamera<frame::Projector> projector;
  Rigid3<frame::Rig, frame::Camera> rig_from_camera;
  Rigid3<frame::Rig, frame::Projector> rig_from_projector;
  Rigid3<frame::Projector, frame::Rig> projector_from_rig;
  Rigid3<frame::Rig, frame::Canvas> rig_from_canvas;
  Rigid3<frame::Canvas, frame::Rig> canvas_from_rig;
  Image<float> board_texture;
  double board_width_mm = 0, board_height_mm = 0;
  TargetState targets;
  Eigen::Vector3f sphere_centre = Eigen::Vector3f::Zero();  // where the sphere stands now (rig)
  // Undistorted normalised coordinates at pixel corners, (W + 1) x (H + 1), for sample rays.
  Image<float> corner_rays;
  // Single-precision shortcuts for the hot path: rig point -> scene texel coordinates, canvas
  // directions -> rig directions, the canvas's x axis in the rig.
  Eigen::Matrix3f texel_from_rig_rotation, rig_from_canvas_rotation;
  Eigen::Vector3f texel_from_rig_translation, canvas_x;
  float sample_angle = 0;  // angular width of one sample's stratum (radians)

  std::optional<RayScene> tracer;  // built by Build
  unsigned painting_geom = 0, wall_geom = 0, board_geom = 0, sphere_geom = 0, white_geom = 0;
  std::array<unsigned, 2> artefact_sphere_geom{};  // the verification's spheres
  unsigned flat_geom = 0;

  Surface SurfaceOf(unsigned geom) const {
    if (geom == painting_geom) return Surface::kPainting;
    if (geom == wall_geom) return Surface::kWall;
    if (geom == board_geom) return Surface::kBoard;
    if (geom == sphere_geom) return Surface::kSphere;
    if (geom == flat_geom || geom == artefact_sphere_geom[0] || geom == artefact_sphere_geom[1])
      return Surface::kArtefact;
    return Surface::kWhiteTarget;
  }

  // A sphere, disabled until placed.
  unsigned AttachSphere(const Eigen::Vector3f& centre, float radius) {
    const unsigned id = tracer->AttachSphere(centre, radius);
    tracer->Enable(id, false);
    return id;
  }

  static std::array<Eigen::Vector3d, 4> FlatCorners(
      const Rigid3<frame::Rig, frame::Flat>& rig_from_flat, std::array<double, 2> size_mm) {
    const double w = size_mm[0] / 2, h = size_mm[1] / 2;
    return {(rig_from_flat * Point3<frame::Flat>(-w, -h, 0)).xyz,
            (rig_from_flat * Point3<frame::Flat>(w, -h, 0)).xyz,
            (rig_from_flat * Point3<frame::Flat>(w, h, 0)).xyz,
            (rig_from_flat * Point3<frame::Flat>(-w, h, 0)).xyz};
  }

  std::array<Eigen::Vector3d, 4> BoardCorners(
      const Rigid3<frame::Rig, frame::Board>& rig_from_board) const {
    const double w = board_width_mm, h = board_height_mm;
    return {(rig_from_board * Point3<frame::Board>(0, 0, 0)).xyz,
            (rig_from_board * Point3<frame::Board>(w, 0, 0)).xyz,
            (rig_from_board * Point3<frame::Board>(w, h, 0)).xyz,
            (rig_from_board * Point3<frame::Board>(0, h, 0)).xyz};
  }

  Status Build();

  void ComputeCornerRays();

  // A light's contribution to one sample, counted if its shadow ray reaches the light.
  struct Candidate {
    Eigen::Vector3f origin, target;
    float rgb[3];
    float u = -1, v = -1;  // the projector pixel, where the light is the projector
  };
  // The shading of one camera sample: what it receives for sure, and what it receives from each
  // light it faces if nothing is in the way.
  struct SampleShade {
    float rgb[3] = {0, 0, 0};
    int candidates = 0;
    Candidate candidate[2];

    void Add(const Eigen::Vector3f& origin, const Eigen::Vector3f& target, const float* value,
             float u = -1, float v = -1) {
      Candidate& c = candidate[candidates++];
      c.origin = origin;
      c.target = target;
      std::copy(value, value + 3, c.rgb);
      c.u = u;
      c.v = v;
    }
  };

  // Radiance leaving `point` towards `to_eye` for a diffuse-plus-Lafortune surface.
  void ShadeLafortune(const LafortuneMaterial& m, const Eigen::Vector3f& point,
                      const Eigen::Vector3f& normal, const Eigen::Vector3f& tangent,
                      const Eigen::Vector3f& to_eye, const Lighting& lighting,
                      SampleShade& shade) const;

  // Shades one camera ray that hit geometry `geom` at distance `t`.
  void ShadeHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t,
                unsigned geom, Eigen::Vector3f ng, const Lighting& lighting,
                SampleShade& shade) const;

  // The radiance of n <= 4 camera samples, traced as one packet with their shadow rays as another.
  // With `taps`, the projector's unoccluded light is appended there instead of added to rgb.
  void TracePacket(int n, const Eigen::Vector3f& origin, const Eigen::Vector3f* directions,
                   const Lighting& lighting, RTCIntersectContext& context, uint64_t& rays,
                   float (*rgb)[3], std::vector<ProjectorTransport::Tap>* taps = nullptr) const;

  // The n x n sample directions (rig frame) of pixel (x, y): antithetic jittered strata. Stratum
  // s and its mirror through the pixel centre take mirrored jitters, so the samples' mean
  // position is the pixel centre and a pixel measures what its centre sees, up to the curvature
  // across it.
  void SampleDirections(int x, int y, int n, uint64_t sample_key, const Eigen::Matrix3f& rotation,
                        Eigen::Vector3f* directions) const;

  // The mean radiance of pixel (x, y)'s samples, traced four at a time (`taps`: as TracePacket).
  void TracePixel(int x, int y, int n, uint64_t sample_key, const Eigen::Matrix3f& rotation,
                  const Eigen::Vector3f& origin, const Lighting& lighting,
                  RTCIntersectContext& context, uint64_t& rays, float* out,
                  std::vector<ProjectorTransport::Tap>* taps = nullptr) const;
};

}  // namespace toile::sim
