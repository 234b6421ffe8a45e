#include "toile/sim/capture.h"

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
#include "toile/sim/random.h"

namespace toile::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kMm2ToM2 = 1e-6;  // irradiance = I / d^2 with d in metres
constexpr float kRayEpsilonMm = 1e-3f;

enum class Surface { kPainting, kWall, kBoard, kSphere, kWhiteTarget, kArtefact };

// The board's albedo texture at 20 texels per mm... bounded to 4096 on a side.
Result<Image<float>> MakeBoardTexture(const BoardOptions& board) {
  const double width_mm = board.width_mm(), height_mm = board.height_mm();
  const double texels_per_mm = std::min(20.0, 4096.0 / std::max(width_mm, height_mm));
  const int w = std::max(16, int(std::lround(width_mm * texels_per_mm)));
  const int h = std::max(16, int(std::lround(height_mm * texels_per_mm)));
  cv::Mat drawn;
  if (board.type == BoardKind::kCharuco) {
    TOILE_ASSIGN_OR_RETURN(const int dictionary, ArucoDictionary(board.dictionary));
    auto charuco = cv::aruco::CharucoBoard::create(board.squares_x, board.squares_y,
                                                   float(board.square_mm), float(board.marker_mm),
                                                   cv::aruco::getPredefinedDictionary(dictionary));
    charuco->draw(cv::Size(w, h), drawn, 0, 1);
  } else {
    drawn = cv::Mat(h, w, CV_8U);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int sx = int(x / double(w) * board.squares_x),
                  sy = int(y / double(h) * board.squares_y);
        drawn.at<uint8_t>(y, x) = ((sx + sy) % 2 == 0) ? 0 : 255;
      }
  }
  Image<float> texture(drawn.cols, drawn.rows, 1);
  for (int y = 0; y < drawn.rows; ++y)
    for (int x = 0; x < drawn.cols; ++x)
      texture(x, y) = static_cast<float>(drawn.at<uint8_t>(y, x) > 127 ? board.white_albedo
                                                                       : board.black_albedo);
  return texture;
}

}  // namespace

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

  Status Build() {
    // Watertight (without it a line of pixels saw the wall through the painting's quad
    // diagonals), and built for the long tracing of a scan.
    TOILE_ASSIGN_OR_RETURN(tracer, RayScene::Create({.high_quality = true, .robust = true}));
    const Painting& p = *painting;
    // The painting: the whole scene heightfield (canvas, frame, wall margin) as a quad mesh,
    // one quad per grid cell (traced faster than Embree's compressed grid geometry here).
    painting_geom = tracer->AttachGrid(p.width(), p.height(), [&](int i, int j) {
      const Point3<frame::Rig> q =
          rig_from_canvas * Point3<frame::Canvas>(p.X(i), p.Y(j), p.height_mm(i, j));
      return Eigen::Vector3f(float(q.x()), float(q.y()), float(q.z()));
    });
    // The wall, far beyond the scene grid, just behind its margin.
    {
      const double z = -p.options.wall_depth_mm - 0.01, big = 5000;
      auto corner = [&](double x, double y) {
        return (rig_from_canvas * Point3<frame::Canvas>(x, y, z)).xyz;
      };
      wall_geom = tracer->AttachQuad(
          {corner(-big, -big), corner(big, -big), corner(big, big), corner(-big, big)});
    }
    // Targets, disabled until placed.
    board_geom = tracer->AttachQuad(BoardCorners(Rigid3<frame::Rig, frame::Board>::Identity()));
    tracer->Enable(board_geom, false);
    {
      const auto& c = rig.targets.sphere_center_mm;
      sphere_centre = Eigen::Vector3f(float(c[0]), float(c[1]), float(c[2]));
      sphere_geom = AttachSphere(sphere_centre, float(rig.targets.sphere_radius_mm));
    }
    for (unsigned& id : artefact_sphere_geom) id = AttachSphere(Eigen::Vector3f::Zero(), 1);
    flat_geom =
        tracer->AttachQuad(FlatCorners(Rigid3<frame::Rig, frame::Flat>::Identity(), {1, 1}));
    tracer->Enable(flat_geom, false);
    {
      const auto& c = rig.targets.white_target_center_mm;
      const double h = rig.targets.white_target_size_mm / 2;
      white_geom = tracer->AttachQuad(
          {Eigen::Vector3d(c[0] - h, c[1] - h, c[2]), Eigen::Vector3d(c[0] + h, c[1] - h, c[2]),
           Eigen::Vector3d(c[0] + h, c[1] + h, c[2]), Eigen::Vector3d(c[0] - h, c[1] + h, c[2])});
      tracer->Enable(white_geom, false);
    }
    return tracer->Commit("the scene");
  }

  void ComputeCornerRays() {
    const auto& k = camera.intrinsics();
    corner_rays = Image<float>(k.width + 1, k.height + 1, 2);
    tbb::parallel_for(0, k.height + 1, [&](int y) {
      for (int x = 0; x <= k.width; ++x) {
        auto n = k.PixelToNormalized(Eigen::Vector2d(x - 0.5, y - 0.5));
        if (!n)
          n = Eigen::Vector2d((x - 0.5 - k.cx) / k.fx,
                              (y - 0.5 - k.cy) / k.fy);  // far outside: pinhole
        corner_rays(x, y, 0) = float(n->x());
        corner_rays(x, y, 1) = float(n->y());
      }
    });
  }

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
                      SampleShade& shade) const {
    const Eigen::Vector3f bitangent = normal.cross(tangent);
    const float v[3] = {to_eye.dot(tangent), to_eye.dot(bitangent), to_eye.dot(normal)};
    const bool specular = m.rho_s[0] > 0 || m.rho_s[1] > 0 || m.rho_s[2] > 0;
    const Eigen::Vector3f origin = point + normal * (4 * kRayEpsilonMm);
    auto add_light = [&](const Eigen::Vector3f& light_pos, double intensity, float u = -1,
                         float v_px = -1) {
      Eigen::Vector3f to_light = light_pos - point;
      const float d2 = to_light.squaredNorm();
      to_light /= std::sqrt(d2);
      const float cos_l = to_light.dot(normal);
      if (cos_l <= 0 || v[2] <= 0) return;
      const float l[3] = {to_light.dot(tangent), to_light.dot(bitangent), cos_l};
      const float e = float(intensity * cos_l / (d2 * kMm2ToM2));
      // The core Lafortune lobe, in single precision on this hot path.
      const float lobe = specular
                             ? LafortuneLobeTerm<float>(float(m.lobe.cx), float(m.lobe.cy),
                                                        float(m.lobe.cz), float(m.lobe.k), v, l)
                             : 0.f;
      float rgb[3];
      for (int c = 0; c < 3; ++c) rgb[c] = (float(m.rho_d[c]) + float(m.rho_s[c]) * lobe) * e;
      shade.Add(origin, light_pos, rgb, u, v_px);
    };
    if (lighting.projector) {
      const Point3<frame::Projector> q =
          projector_from_rig * Point3<frame::Rig>(point.cast<double>());
      if (auto px = projector.Project(q); px && projector.intrinsics().Contains(*px)) {
        const float emission = BilinearSample(*lighting.projector, px->x(), px->y(), 0);
        if (emission > 0)
          add_light(rig_from_projector.translation().cast<float>(),
                    rig.projector.intensity_w_sr * emission, float(px->x()), float(px->y()));
      }
    }
    if (lighting.lamp_on && lighting.lamp_intensity_w_sr > 0) {
      add_light(lighting.lamp_position.xyz.cast<float>(), lighting.lamp_intensity_w_sr);
    }
    for (int c = 0; c < 3; ++c) shade.rgb[c] += float(m.rho_d[c] * lighting.ambient_irradiance);
  }

  // Shades one camera ray that hit geometry `geom` at distance `t`.
  void ShadeHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float t,
                unsigned geom, Eigen::Vector3f ng, const Lighting& lighting,
                SampleShade& shade) const {
    const Eigen::Vector3f point = origin + t * direction;
    const Eigen::Vector3f to_eye = -direction;
    ng.normalize();
    if (ng.dot(to_eye) < 0) ng = -ng;
    const Painting& p = *painting;
    switch (SurfaceOf(geom)) {
      case Surface::kPainting: {
        // Texel coordinates of the hit, then the heightfield's normal there (bilinear).
        const Eigen::Vector3f c = texel_from_rig_rotation * point + texel_from_rig_translation;
        const float fi = std::clamp(c.x(), 0.f, float(p.width() - 1)),
                    fj = std::clamp(c.y(), 0.f, float(p.height() - 1));
        const int i0 = std::min(int(fi), p.width() - 2), j0 = std::min(int(fj), p.height() - 2);
        const float ax = fi - i0, ay = fj - j0;
        const float* n00 = p.normal.view().pixel(i0, j0);
        const float* n10 = n00 + 3;
        const float* n01 = p.normal.view().pixel(i0, j0 + 1);
        const float* n11 = n01 + 3;
        Eigen::Vector3f n_canvas;
        for (int k = 0; k < 3; ++k) {
          n_canvas[k] =
              (1 - ay) * ((1 - ax) * n00[k] + ax * n10[k]) + ay * ((1 - ax) * n01[k] + ax * n11[k]);
        }
        // A cell across two surfaces (the rabbet's wall between canvas and frame) is a facet.
        const uint8_t r00 = p.region(i0, j0);
        const bool crease = p.region(i0 + 1, j0) != r00 || p.region(i0, j0 + 1) != r00 ||
                            p.region(i0 + 1, j0 + 1) != r00;
        Eigen::Vector3f normal = crease ? ng : (rig_from_canvas_rotation * n_canvas).normalized();
        if (normal.dot(to_eye) <= 0)
          normal = ng;  // seen edge-on past a smoothed normal: use the facet
        const int ti = std::min(int(fi + 0.5f), p.width() - 1),
                  tj = std::min(int(fj + 0.5f), p.height() - 1);
        const Eigen::Vector3f tangent = (canvas_x - normal * normal.dot(canvas_x)).normalized();
        ShadeLafortune(p.MaterialAt(ti, tj), point, normal, tangent, to_eye, lighting, shade);
        return;
      }
      case Surface::kWall:
        ShadeLafortune(p.materials[0], point, ng, (canvas_x - ng * ng.dot(canvas_x)).normalized(),
                       to_eye, lighting, shade);
        return;
      case Surface::kWhiteTarget:
      case Surface::kArtefact:
      case Surface::kBoard: {
        double albedo = SurfaceOf(geom) == Surface::kArtefact ? rig.targets.artefact_albedo
                                                              : rig.targets.white_target_albedo;
        if (SurfaceOf(geom) == Surface::kBoard) {
          const Point3<frame::Board> b =
              targets.board->Inverse() * Point3<frame::Rig>(point.cast<double>());
          const double tx = b.x() / board_width_mm * board_texture.width() - 0.5;
          const double ty = b.y() / board_height_mm * board_texture.height() - 0.5;
          albedo = BilinearSample(board_texture, tx, ty, 0);
        }
        LafortuneMaterial m;
        m.rho_d = {albedo / kPi, albedo / kPi, albedo / kPi};
        m.rho_s = {0, 0, 0};
        ShadeLafortune(m, point, ng, (canvas_x - ng * ng.dot(canvas_x)).normalized(), to_eye,
                       lighting, shade);
        return;
      }
      case Surface::kSphere: {
        // Chrome: a mirror of reflectance 0.6 showing the lamp (an emitting sphere) and the
        // ambient. The lamp's image is far smaller than a pixel, so the part of this sample's
        // footprint that reflects the lamp is integrated on an 8 x 8 grid of sub-rays against
        // the analytic sphere (point sampling would miss most highlights).
        constexpr float kReflectance = 0.6f;
        const float ambient = kReflectance * float(lighting.ambient_irradiance / kPi);
        shade.rgb[0] = shade.rgb[1] = shade.rgb[2] = ambient;
        if (!(lighting.lamp_on && lighting.lamp_intensity_w_sr > 0)) return;
        const Eigen::Vector3f lamp = lighting.lamp_position.xyz.cast<float>();
        const float lamp_r = float(rig.arm.lamp_radius_mm);
        const Eigen::Vector3f centre = sphere_centre;
        const float radius = float(rig.targets.sphere_radius_mm);
        const Eigen::Vector3f u = direction.unitOrthogonal(), w = direction.cross(u);
        constexpr int kSub = 8;
        int hits = 0;
        Eigen::Vector3f hit_point = point, hit_normal = ng, hit_target = lamp;
        for (int b = 0; b < kSub; ++b) {
          for (int a = 0; a < kSub; ++a) {
            const Eigen::Vector3f d = (direction + ((a + 0.5f) / kSub - 0.5f) * sample_angle * u +
                                       ((b + 0.5f) / kSub - 0.5f) * sample_angle * w)
                                          .normalized();
            const Eigen::Vector3f oc = origin - centre;
            const float half_b = oc.dot(d), c = oc.squaredNorm() - radius * radius,
                        disc = half_b * half_b - c;
            if (disc < 0) continue;
            const float t_hit = -half_b - std::sqrt(disc);
            if (t_hit <= 0) continue;
            const Eigen::Vector3f q = origin + t_hit * d, n = (q - centre) / radius;
            const Eigen::Vector3f r = d - 2 * d.dot(n) * n;
            const Eigen::Vector3f to_lamp = lamp - q;
            const float along = to_lamp.dot(r);
            if (along > 0 && (to_lamp - along * r).squaredNorm() < lamp_r * lamp_r) {
              if (hits++ == 0) {
                hit_point = q;
                hit_normal = n;
                hit_target = q + along * r;
              }
            }
          }
        }
        if (hits == 0) return;
        // The lamp replaces the ambient over the fraction of the footprint that sees it.
        const float lamp_radiance =
            kReflectance * float(lighting.lamp_intensity_w_sr / (kPi * lamp_r * lamp_r * kMm2ToM2));
        const float value = (lamp_radiance - ambient) * float(hits) / (kSub * kSub);
        const float rgb[3] = {value, value, value};
        shade.Add(hit_point + hit_normal * (4 * kRayEpsilonMm), hit_target, rgb);
        return;
      }
    }
  }

  // The radiance of n <= 4 camera samples, traced as one packet with their shadow rays as another.
  // With `taps`, the projector's unoccluded light is appended there instead of added to rgb.
  void TracePacket(int n, const Eigen::Vector3f& origin, const Eigen::Vector3f* directions,
                   const Lighting& lighting, RTCIntersectContext& context, uint64_t& rays,
                   float (*rgb)[3], std::vector<ProjectorTransport::Tap>* taps = nullptr) const {
    alignas(16) int valid[4];
    RTCRayHit4 rh;
    for (int k = 0; k < 4; ++k) {
      valid[k] = k < n ? -1 : 0;
      rh.ray.org_x[k] = origin.x();
      rh.ray.org_y[k] = origin.y();
      rh.ray.org_z[k] = origin.z();
      rh.ray.dir_x[k] = directions[k < n ? k : 0].x();
      rh.ray.dir_y[k] = directions[k < n ? k : 0].y();
      rh.ray.dir_z[k] = directions[k < n ? k : 0].z();
      rh.ray.tnear[k] = 0;
      rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
      rh.ray.mask[k] = 0xFFFFFFFF;
      rh.ray.flags[k] = 0;
      rh.ray.time[k] = 0;
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    }
    rays += n;
    rtcIntersect4(valid, tracer->scene(), &context, &rh);
    SampleShade shades[4];
    for (int k = 0; k < n; ++k) {
      if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      ShadeHit(origin, directions[k], rh.ray.tfar[k], rh.hit.geomID[k],
               Eigen::Vector3f(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]), lighting,
               shades[k]);
    }
    // Up to two shadow rays a sample, traced together.
    alignas(32) int shadow_valid[8];
    RTCRay8 shadow;
    int owner[8], slot[8];
    int count = 0;
    for (int k = 0; k < n; ++k) {
      for (int c = 0; c < shades[k].candidates; ++c) {
        const Candidate& cand = shades[k].candidate[c];
        Eigen::Vector3f d = cand.target - cand.origin;
        const float length = d.norm();
        d /= length;
        shadow.org_x[count] = cand.origin.x();
        shadow.org_y[count] = cand.origin.y();
        shadow.org_z[count] = cand.origin.z();
        shadow.dir_x[count] = d.x();
        shadow.dir_y[count] = d.y();
        shadow.dir_z[count] = d.z();
        shadow.tnear[count] = kRayEpsilonMm;
        shadow.tfar[count] = length * (1 - 1e-5f);
        shadow.mask[count] = 0xFFFFFFFF;
        shadow.flags[count] = 0;
        shadow.time[count] = 0;
        owner[count] = k;
        slot[count] = c;
        ++count;
      }
    }
    for (int i = 0; i < 8; ++i) shadow_valid[i] = i < count ? -1 : 0;
    if (count > 0) {
      rays += count;
      rtcOccluded8(shadow_valid, tracer->scene(), &context, &shadow);
    }
    for (int k = 0; k < n; ++k) std::copy(shades[k].rgb, shades[k].rgb + 3, rgb[k]);
    for (int i = 0; i < count; ++i) {
      if (shadow.tfar[i] < 0) continue;  // occluded
      const Candidate& cand = shades[owner[i]].candidate[slot[i]];
      if (taps && cand.u >= 0) {
        taps->push_back({cand.u, cand.v, {cand.rgb[0], cand.rgb[1], cand.rgb[2]}});
        continue;
      }
      for (int c = 0; c < 3; ++c) rgb[owner[i]][c] += cand.rgb[c];
    }
  }

  // The n x n sample directions (rig frame) of pixel (x, y): antithetic jittered strata. Stratum
  // s and its mirror through the pixel centre take mirrored jitters, so the samples' mean
  // position is the pixel centre and a pixel measures what its centre sees, up to the curvature
  // across it.
  void SampleDirections(int x, int y, int n, uint64_t sample_key, const Eigen::Matrix3f& rotation,
                        Eigen::Vector3f* directions) const {
    CounterRng rng(sample_key, uint64_t(y) * camera.width() + x);
    const float* c00 = corner_rays.view().pixel(x, y);
    const float* c10 = corner_rays.view().pixel(x + 1, y);
    const float* c01 = corner_rays.view().pixel(x, y + 1);
    const float* c11 = corner_rays.view().pixel(x + 1, y + 1);
    float jitter[64][2];
    for (int s = 0; s < n * n; ++s) {
      const int mirror = n * n - 1 - s;
      if (s < mirror) {
        jitter[s][0] = float(rng.Uniform());
        jitter[s][1] = float(rng.Uniform());
      } else if (s == mirror) {
        jitter[s][0] = jitter[s][1] = 0.5f;
      } else {
        jitter[s][0] = 1 - jitter[mirror][0];
        jitter[s][1] = 1 - jitter[mirror][1];
      }
    }
    for (int s = 0; s < n * n; ++s) {
      const int sx = s % n, sy = s / n;
      const float fx = (sx + jitter[s][0]) / n, fy = (sy + jitter[s][1]) / n;
      // Bilinear interpolation of the undistorted corner rays.
      const float nx =
          (1 - fy) * ((1 - fx) * c00[0] + fx * c10[0]) + fy * ((1 - fx) * c01[0] + fx * c11[0]);
      const float ny =
          (1 - fy) * ((1 - fx) * c00[1] + fx * c10[1]) + fy * ((1 - fx) * c01[1] + fx * c11[1]);
      directions[s] = (rotation * Eigen::Vector3f(nx, ny, 1)).normalized();
    }
  }

  // The mean radiance of pixel (x, y)'s samples, traced four at a time (`taps`: as TracePacket).
  void TracePixel(int x, int y, int n, uint64_t sample_key, const Eigen::Matrix3f& rotation,
                  const Eigen::Vector3f& origin, const Lighting& lighting,
                  RTCIntersectContext& context, uint64_t& rays, float* out,
                  std::vector<ProjectorTransport::Tap>* taps = nullptr) const {
    Eigen::Vector3f directions[64];
    SampleDirections(x, y, n, sample_key, rotation, directions);
    const size_t first_tap = taps ? taps->size() : 0;
    float sum[3] = {0, 0, 0};
    for (int s = 0; s < n * n; s += 4) {
      const int count = std::min(4, n * n - s);
      float rgb[4][3];
      TracePacket(count, origin, directions + s, lighting, context, rays, rgb, taps);
      for (int k = 0; k < count; ++k)
        for (int c = 0; c < 3; ++c) sum[c] += rgb[k][c];
    }
    const float inv_samples = 1.0f / float(n * n);
    for (int c = 0; c < 3; ++c) out[c] = sum[c] * inv_samples;
    if (taps)
      for (size_t t = first_tap; t < taps->size(); ++t)
        for (float& c : (*taps)[t].rgb) c *= inv_samples;
  }
};

CaptureRenderer::CaptureRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CaptureRenderer::~CaptureRenderer() = default;

Result<std::unique_ptr<CaptureRenderer>> CaptureRenderer::Create(
    const SimRigOptions& rig, std::shared_ptr<const Painting> painting) {
  TOILE_RETURN_IF_ERROR(rig.Validate());
  if (!painting) return MakeError(ErrorCode::kInvalidArgument, "CaptureRenderer needs a painting");
  auto impl = std::make_unique<Impl>();
  impl->rig = rig;
  impl->painting = std::move(painting);
  impl->camera = PinholeCamera<frame::Camera>(rig.camera.intrinsics.ToIntrinsics());
  impl->projector = PinholeCamera<frame::Projector>(rig.projector.intrinsics.ToIntrinsics());
  impl->rig_from_camera = rig.camera.pose.RigFrom<frame::Camera>();
  impl->rig_from_projector = rig.projector.pose.RigFrom<frame::Projector>();
  impl->projector_from_rig = impl->rig_from_projector.Inverse();
  impl->rig_from_canvas = rig.RigFromCanvas(*impl->painting);
  impl->canvas_from_rig = impl->rig_from_canvas.Inverse();
  impl->sample_angle =
      float(1.0 / (impl->camera.intrinsics().fx * std::sqrt(double(rig.camera.samples_per_pixel))));
  {
    const Painting& p = *impl->painting;
    Eigen::Matrix3d scale = Eigen::Vector3d(1 / p.pitch_mm, 1 / p.pitch_mm, 1).asDiagonal();
    impl->texel_from_rig_rotation = (scale * impl->canvas_from_rig.rotation_matrix()).cast<float>();
    impl->texel_from_rig_translation =
        (scale * impl->canvas_from_rig.translation() + Eigen::Vector3d(p.canvas_x0, p.canvas_y0, 0))
            .cast<float>();
    impl->rig_from_canvas_rotation = impl->rig_from_canvas.rotation_matrix().cast<float>();
    impl->canvas_x = impl->rig_from_canvas_rotation.col(0);
  }
  TOILE_ASSIGN_OR_RETURN(impl->board_texture, MakeBoardTexture(rig.targets.board));
  impl->board_width_mm = rig.targets.board.squares_x * rig.targets.board.square_mm;
  impl->board_height_mm = rig.targets.board.squares_y * rig.targets.board.square_mm;
  TOILE_RETURN_IF_ERROR(impl->Build());
  impl->ComputeCornerRays();
  return std::unique_ptr<CaptureRenderer>(new CaptureRenderer(std::move(impl)));
}

Status CaptureRenderer::SetTargets(const TargetState& targets) {
  Impl& m = *impl_;
  if (targets.artefact_spheres.size() > m.artefact_sphere_geom.size())
    return MakeError(ErrorCode::kInvalidArgument, "the simulator places at most {} spheres, not {}",
                     m.artefact_sphere_geom.size(), targets.artefact_spheres.size());
  RayScene& tracer = *m.tracer;
  if (targets.board) tracer.SetQuad(m.board_geom, m.BoardCorners(*targets.board));
  tracer.Enable(m.board_geom, targets.board.has_value());
  if (targets.sphere) {
    const auto& d = m.rig.targets.sphere_center_mm;
    const Eigen::Vector3d c = targets.sphere_center_mm.value_or(Eigen::Vector3d(d[0], d[1], d[2]));
    m.sphere_centre = c.cast<float>();
    tracer.MoveSphere(m.sphere_geom, m.sphere_centre, float(m.rig.targets.sphere_radius_mm));
  }
  tracer.Enable(m.sphere_geom, targets.sphere);
  for (size_t k = 0; k < m.artefact_sphere_geom.size(); ++k) {
    const bool placed = k < targets.artefact_spheres.size();
    if (placed)
      tracer.MoveSphere(m.artefact_sphere_geom[k], targets.artefact_spheres[k].cast<float>(),
                        float(targets.artefact_sphere_radius_mm));
    tracer.Enable(m.artefact_sphere_geom[k], placed);
  }
  if (targets.flat) tracer.SetQuad(m.flat_geom, m.FlatCorners(*targets.flat, targets.flat_size_mm));
  tracer.Enable(m.flat_geom, targets.flat.has_value());
  tracer.Enable(m.white_geom, targets.white_target);
  tracer.Enable(m.painting_geom, targets.painting);
  const Status built = tracer.Commit("the targets");
  m.targets = targets;
  return built;
}

const TargetState& CaptureRenderer::targets() const { return impl_->targets; }
const SimRigOptions& CaptureRenderer::rig() const { return impl_->rig; }
const Painting& CaptureRenderer::painting() const { return *impl_->painting; }
const PinholeCamera<frame::Camera>& CaptureRenderer::camera() const { return impl_->camera; }
const PinholeCamera<frame::Projector>& CaptureRenderer::projector() const {
  return impl_->projector;
}
const Rigid3<frame::Rig, frame::Camera>& CaptureRenderer::rig_from_camera() const {
  return impl_->rig_from_camera;
}
const Rigid3<frame::Rig, frame::Projector>& CaptureRenderer::rig_from_projector() const {
  return impl_->rig_from_projector;
}
const Rigid3<frame::Rig, frame::Canvas>& CaptureRenderer::rig_from_canvas() const {
  return impl_->rig_from_canvas;
}
const Image<float>& CaptureRenderer::board_texture() const { return impl_->board_texture; }
double CaptureRenderer::board_width_mm() const { return impl_->board_width_mm; }
double CaptureRenderer::board_height_mm() const { return impl_->board_height_mm; }

Image<float> CaptureRenderer::RenderRadiance(const Lighting& lighting, uint64_t sample_key,
                                             RenderStats* stats) const {
  const Impl& m = *impl_;
  const int w = m.camera.width(), h = m.camera.height();
  const int n = static_cast<int>(std::lround(std::sqrt(m.rig.camera.samples_per_pixel)));
  Image<float> radiance(w, h, 3, 0.f);
  const Eigen::Matrix3f rotation = m.rig_from_camera.rotation_matrix().cast<float>();
  const Eigen::Vector3f origin = m.rig_from_camera.translation().cast<float>();
  std::atomic<uint64_t> total_rays{0};
  const auto start = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    uint64_t rays = 0;
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < w; ++x)
        m.TracePixel(x, y, n, sample_key, rotation, origin, lighting, context, rays,
                     radiance.view().pixel(x, y));
    total_rays += rays;
  });
  if (stats) {
    stats->rays = total_rays.load();
    stats->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return radiance;
}

ProjectorTransport CaptureRenderer::TraceProjectorTransport(double ambient_irradiance,
                                                            uint64_t sample_key,
                                                            RenderStats* stats) const {
  const Impl& m = *impl_;
  const int w = m.camera.width(), h = m.camera.height();
  const int n = static_cast<int>(std::lround(std::sqrt(m.rig.camera.samples_per_pixel)));
  // Full white: every sample the projector reaches gets its tap, at unit emission.
  const Image<float> white(m.projector.width(), m.projector.height(), 1, 1.f);
  Lighting lighting;
  lighting.projector = &white;
  lighting.ambient_irradiance = ambient_irradiance;
  const Eigen::Matrix3f rotation = m.rig_from_camera.rotation_matrix().cast<float>();
  const Eigen::Vector3f origin = m.rig_from_camera.translation().cast<float>();
  ProjectorTransport out;
  out.ambient = Image<float>(w, h, 3, 0.f);
  std::vector<std::vector<ProjectorTransport::Tap>> row_taps(h);
  std::vector<std::vector<uint32_t>> row_counts(h, std::vector<uint32_t>(w));
  std::atomic<uint64_t> total_rays{0};
  const auto start = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    uint64_t rays = 0;
    for (int y = rows.begin(); y < rows.end(); ++y) {
      std::vector<ProjectorTransport::Tap>& taps = row_taps[size_t(y)];
      for (int x = 0; x < w; ++x) {
        const size_t before = taps.size();
        m.TracePixel(x, y, n, sample_key, rotation, origin, lighting, context, rays,
                     out.ambient.view().pixel(x, y), &taps);
        row_counts[size_t(y)][size_t(x)] = uint32_t(taps.size() - before);
      }
    }
    total_rays += rays;
  });
  out.first.reserve(size_t(w) * size_t(h) + 1);
  out.first.push_back(0);
  for (int y = 0; y < h; ++y) {
    for (const uint32_t count : row_counts[size_t(y)])
      out.first.push_back(out.first.back() + count);
    out.taps.insert(out.taps.end(), row_taps[size_t(y)].begin(), row_taps[size_t(y)].end());
    std::vector<ProjectorTransport::Tap>().swap(row_taps[size_t(y)]);
  }
  if (stats) {
    stats->rays = total_rays.load();
    stats->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return out;
}

Image<float> RenderThrough(const ProjectorTransport& transport, const Image<float>* emission) {
  const int w = transport.ambient.width(), h = transport.ambient.height();
  Image<float> radiance = transport.ambient.Clone();
  if (!emission) return radiance;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const size_t p = size_t(y) * size_t(w) + size_t(x);
        float* out = radiance.view().pixel(x, y);
        for (uint32_t t = transport.first[p]; t < transport.first[p + 1]; ++t) {
          const ProjectorTransport::Tap& tap = transport.taps[t];
          const float e = BilinearSample(*emission, tap.u, tap.v, 0);
          for (int c = 0; c < 3; ++c) out[c] += tap.rgb[c] * e;
        }
      }
  });
  return radiance;
}

TruePoints CaptureRenderer::RenderTruePoints() const {
  const Impl& m = *impl_;
  const auto& k = m.camera.intrinsics();
  TruePoints out{Image<float>(k.width, k.height, 3, std::numeric_limits<float>::quiet_NaN()),
                 Image<uint8_t>(k.width, k.height, 1, uint8_t(SurfaceCode::kNothing)),
                 Image<uint8_t>(k.width, k.height, 1, 0)};
  const Rigid3<frame::Camera, frame::Rig> camera_from_rig = m.rig_from_camera.Inverse();
  const Eigen::Vector3f projector_centre = m.rig_from_projector.translation().cast<float>();
  const Painting& p = *m.painting;
  tbb::parallel_for(0, k.height, [&](int y) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int x = 0; x < k.width; ++x) {
      auto ray = m.camera.RayThroughPixel({double(x), double(y)});
      if (!ray) continue;
      const Ray3<frame::Rig> r = m.rig_from_camera * *ray;
      RTCRayHit rh{};
      rh.ray.org_x = float(r.origin.x());
      rh.ray.org_y = float(r.origin.y());
      rh.ray.org_z = float(r.origin.z());
      rh.ray.dir_x = float(r.direction.x());
      rh.ray.dir_y = float(r.direction.y());
      rh.ray.dir_z = float(r.direction.z());
      rh.ray.tfar = std::numeric_limits<float>::infinity();
      rh.ray.mask = 0xFFFFFFFF;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(m.tracer->scene(), &context, &rh);
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
      const Point3<frame::Rig> hit = r.At(rh.ray.tfar);
      const Point3<frame::Camera> q = camera_from_rig * hit;
      float* o = out.xyz.view().pixel(x, y);
      o[0] = float(q.x());
      o[1] = float(q.y());
      o[2] = float(q.z());
      SurfaceCode code = SurfaceCode::kTarget;
      if (rh.hit.geomID == m.painting_geom) {
        // A cell between canvas texels and frame or wall texels is the frame's inner side (or
        // the frame's outer one) where it rises above its canvas texels: a point at their
        // level (within 0.05 mm) is the canvas meeting the frame.
        const Eigen::Vector3f t =
            m.texel_from_rig_rotation * hit.xyz.cast<float>() + m.texel_from_rig_translation;
        const int i0 = std::clamp(int(std::floor(t.x())), 0, p.width() - 1),
                  j0 = std::clamp(int(std::floor(t.y())), 0, p.height() - 1);
        const int i1 = std::min(i0 + 1, p.width() - 1), j1 = std::min(j0 + 1, p.height() - 1);
        bool frame = false, wall = false, canvas = false;
        float canvas_top = -std::numeric_limits<float>::infinity();
        for (const auto& [i, j] : {std::pair{i0, j0}, {i1, j0}, {i0, j1}, {i1, j1}}) {
          const Region region = Region(p.region(i, j));
          frame |= region == Region::kFrame;
          wall |= region == Region::kWall;
          if (region == Region::kCanvas) {
            canvas = true;
            canvas_top = std::max(canvas_top, p.height_mm(i, j));
          }
        }
        const bool at_canvas_level = canvas && t.z() <= canvas_top + 0.05f;
        code = (frame || wall) && !at_canvas_level
                   ? (frame ? SurfaceCode::kFrame : SurfaceCode::kWall)
                   : SurfaceCode::kCanvas;
      } else if (rh.hit.geomID == m.wall_geom) {
        code = SurfaceCode::kWall;
      }
      out.surface(x, y) = uint8_t(code);
      Eigen::Vector3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
      ng.normalize();
      const Eigen::Vector3f point = hit.xyz.cast<float>();
      if (ng.dot(-r.direction.xyz.cast<float>()) < 0) ng = -ng;
      const bool facing = ng.dot(projector_centre - point) > 0;
      out.projector_lit(x, y) = facing && !m.tracer->Occluded(point + ng * (4 * kRayEpsilonMm),
                                                              projector_centre, kRayEpsilonMm);
    }
  });
  return out;
}

RigCalibration CaptureRenderer::TrueCalibration() const {
  RigCalibration c;
  c.source = "simulator truth";
  c.camera = impl_->camera.intrinsics();
  c.projector = impl_->projector.intrinsics();
  c.projector_from_camera = impl_->projector_from_rig * impl_->rig_from_camera;
  const SimRigOptions& rig = impl_->rig;
  ArmCalibration arm;
  arm.camera_from_arm = impl_->rig_from_camera.Inverse() * rig.arm.RigFromArm();
  arm.axes = rig.arm.Axes();
  arm.sphere_radius_mm = rig.targets.sphere_radius_mm;
  arm.lamp_positions = int(rig.scan.LampPositions().size());
  c.arm = arm;
  // The sensor at 0 dB of gain, read out at the scan's depth as its frames are (devices.cc), and
  // the lamp, isotropic, proportional to its setting.
  const SensorOptions sensor = rig.camera.sensor.AtDepth(drivers::BitDepth(rig.scan.pixel_format));
  RadiometricCalibration radiometry;
  radiometry.dark_level_dn = sensor.dark_level_dn;
  radiometry.full_scale_dn = sensor.max_dn();
  radiometry.gamma = sensor.gamma;
  radiometry.lamp_intensity = 1;
  const double scale =
      sensor.electrons_per_radiance_us / sensor.electrons_per_dn() * rig.arm.lamp_intensity_w_sr;
  radiometry.lamp_scale = {scale, scale, scale};
  radiometry.target_albedo = rig.targets.white_target_albedo;
  c.radiometry = radiometry;
  return c;
}

Status WriteCameraTruth(const CaptureRenderer& renderer, const std::filesystem::path& directory) {
  TOILE_RETURN_IF_ERROR(CreateDirectories(directory));
  TOILE_RETURN_IF_ERROR(
      WriteCalibration(directory / "calibration.yaml", renderer.TrueCalibration()));
  const TruePoints truth = renderer.RenderTruePoints();
  Image<float> surface(truth.surface.width(), truth.surface.height(), 1),
      lit(surface.width(), surface.height(), 1);
  for (size_t i = 0; i < surface.size(); ++i) {
    surface.values()[i] = truth.surface.values()[i];
    lit.values()[i] = truth.projector_lit.values()[i];
  }
  return WriteExrPlanes(directory / "camera_truth.exr", {{"X", truth.xyz.view(), 0},
                                                         {"Y", truth.xyz.view(), 1},
                                                         {"Z", truth.xyz.view(), 2},
                                                         {"surface", surface.view(), 0},
                                                         {"projector_lit", lit.view(), 0}});
}

Image<float> TruePoints::LitCanvas() const {
  Image<float> out = xyz.Clone();
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x)
      if (surface(x, y) != uint8_t(SurfaceCode::kCanvas) || !projector_lit(x, y))
        for (int c = 0; c < 3; ++c) out(x, y, c) = std::numeric_limits<float>::quiet_NaN();
  return out;
}

Result<TruePoints> ReadCameraTruth(const std::filesystem::path& directory) {
  const std::filesystem::path file = directory / "camera_truth.exr";
  TOILE_ASSIGN_OR_RETURN(ExrImage image,
                         ReadExr(file, {"X", "Y", "Z", "surface"}));  // four at most a read
  TOILE_ASSIGN_OR_RETURN(ExrImage lit, ReadExr(file, {"projector_lit"}));
  const int w = image.pixels.width(), h = image.pixels.height();
  TruePoints t{Image<float>(w, h, 3), Image<uint8_t>(w, h, 1), Image<uint8_t>(w, h, 1)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float* p = image.pixels.view().pixel(x, y);
      for (int c = 0; c < 3; ++c) t.xyz(x, y, c) = p[c];
      t.surface(x, y) = uint8_t(std::clamp(std::lround(p[3]), 0L, 255L));
      t.projector_lit(x, y) = lit.pixels(x, y) > 0.5f ? 1 : 0;
    }
  return t;
}

Image<float> ProjectorEmission(ConstImageView<uint8_t> pattern,
                               const SimProjectorOptions& projector) {
  Image<float> emission(pattern.width(), pattern.height(), 1);
  float lut[256];
  for (int v = 0; v < 256; ++v) {
    lut[v] = float(projector.black_level +
                   (1 - projector.black_level) * std::pow(v / 255.0, projector.gamma));
  }
  for (int y = 0; y < pattern.height(); ++y)
    for (int x = 0; x < pattern.width(); ++x) emission(x, y) = lut[pattern(x, y)];
  if (projector.blur_px > 0) {
    cv::Mat mat = ToMat(emission);
    cv::GaussianBlur(mat, mat, cv::Size(0, 0), projector.blur_px, projector.blur_px,
                     cv::BORDER_REPLICATE);
  }
  return emission;
}

AnyImage Expose(const Image<float>& radiance, const SensorOptions& sensor, double exposure_us,
                double gain_db, uint64_t noise_key) {
  const int w = radiance.width(), h = radiance.height();
  const bool mosaic = sensor.color && sensor.mosaic;
  const int channels = sensor.color && !mosaic ? 3 : 1;
  const double e_per_dn = sensor.electrons_per_dn() / std::pow(10.0, gain_db / 20.0);
  const double max_dn = sensor.max_dn();
  const double scale = sensor.electrons_per_radiance_us * exposure_us;
  const double read2 = sensor.read_noise_e * sensor.read_noise_e;
  auto convert = [&](auto* out_image) {
    using T = std::remove_pointer_t<decltype(out_image->data())>;
    tbb::parallel_for(0, h, [&](int y) {
      for (int x = 0; x < w; ++x) {
        const float* in = radiance.view().pixel(x, y);
        CounterRng rng(noise_key, uint64_t(y) * w + x);
        for (int c = 0; c < channels; ++c) {
          const double l = mosaic         ? in[(x & 1) + (y & 1)]
                           : sensor.color ? in[c]
                                          : (in[0] + in[1] + in[2]) / 3.0;
          const double mean = std::max(0.0, l * scale);
          double electrons = mean;
          if (sensor.noise) {
            if (mean > 64) {
              // Shot and read noise together: a normal of variance mean + read^2 (the normal
              // approximation of the Poisson count is exact to well under the read noise here).
              electrons =
                  std::min(mean + std::sqrt(mean + read2) * rng.Gaussian(), sensor.full_well_e);
            } else {
              electrons = rng.Poisson(mean) + sensor.read_noise_e * rng.Gaussian();
            }
          }
          electrons = std::min(electrons, sensor.full_well_e);
          double dn = sensor.dark_level_dn + electrons / e_per_dn;
          if (sensor.gamma != 1.0) {
            const double linear =
                std::clamp((dn - sensor.dark_level_dn) / (max_dn - sensor.dark_level_dn), 0.0, 1.0);
            dn = sensor.dark_level_dn +
                 (max_dn - sensor.dark_level_dn) * std::pow(linear, 1.0 / sensor.gamma);
          }
          (*out_image)(x, y, c) = static_cast<T>(std::clamp(std::round(dn), 0.0, max_dn));
        }
      }
    });
  };
  if (sensor.bit_depth == 8) {
    Image<uint8_t> out(w, h, channels);
    convert(&out);
    return out;
  }
  Image<uint16_t> out(w, h, channels);
  convert(&out);
  return out;
}

}  // namespace toile::sim
