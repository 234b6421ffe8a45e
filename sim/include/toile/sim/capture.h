// The capture renderer: the simulated scene (the painting's heightfield with its frame and the
// wall, and the calibration targets) ray-traced with Embree 3 from the camera, lit by the
// projector (a textured point light), the lamp on the arm (a point light) and stray ambient
// light, with shadows, Lafortune shading and stratified supersampling; then the sensor model
// turns radiance into a frame.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "toile/core/calibration.h"
#include "toile/core/camera_model.h"
#include "toile/core/image.h"
#include "toile/sim/painting.h"
#include "toile/sim/rig.h"

namespace toile::sim {

// What a camera pixel sees, in RenderTruePoints' surface channel.
enum class SurfaceCode : int { kNothing = 0, kCanvas = 1, kFrame = 2, kWall = 3, kTarget = 4 };

// Per camera pixel: the point (camera frame, mm) that the ray through the pixel's centre meets
// first (NaN where it meets nothing), what it is, and whether the projector lights it (a point in
// the projector's shadow, behind the frame or a tall stroke, cannot be measured by any decoder).
struct TruePoints {
  Image<float> xyz;              // 3 channels
  Image<uint8_t> surface;        // SurfaceCode
  Image<uint8_t> projector_lit;  // 1 where a straight line reaches the projector's centre

  // The canvas's points the projector lights (where a geometry scan measures), NaN elsewhere.
  Image<float> LitCanvas() const;
};

// Writes calibration.yaml (the exact calibration) and camera_truth.exr (channels X, Y, Z,
// surface, projector_lit per camera pixel) into `directory`.
class CaptureRenderer;
Status WriteCameraTruth(const CaptureRenderer& renderer, const std::filesystem::path& directory);
// Reads camera_truth.exr back from `directory`; errors name the file.
Result<TruePoints> ReadCameraTruth(const std::filesystem::path& directory);

// What lights the scene for one capture.
struct Lighting {
  // The projector's emitted light per pixel, linear, 1 = full white (nullptr: projector dark).
  const Image<float>* projector = nullptr;
  bool lamp_on = false;
  Point3<frame::Rig> lamp_position;
  double lamp_intensity_w_sr = 0;
  double ambient_irradiance = 0;
};

// Which targets stand in the scene (they occlude the painting).
struct TargetState {
  std::optional<Rigid3<frame::Rig, frame::Board>> board;  // rig_from_board, or no board
  bool sphere = false;
  bool white_target = false;
  bool painting = true;  // false: the painting and its frame taken down (the wall stays)
  std::optional<Eigen::Vector3d> sphere_center_mm;  // rig frame; default targets.sphere_center_mm
  // The verification's matte artefacts (targets.artefact_albedo): at most two spheres (the
  // probing sphere, or the ball bar's two; centres in the rig frame) and the optical flat.
  std::vector<Eigen::Vector3d> artefact_spheres;
  double artefact_sphere_radius_mm = 0;
  std::optional<Rigid3<frame::Rig, frame::Flat>> flat;  // rig_from_flat
  std::array<double, 2> flat_size_mm{0, 0};

  // The white target alone, the painting taken down (the radiometric calibration).
  static TargetState WhiteTarget() {
    TargetState t;
    t.white_target = true;
    t.painting = false;
    return t;
  }
  static TargetState Board(const Rigid3<frame::Rig, frame::Board>& rig_from_board) {
    TargetState t;
    t.board = rig_from_board;
    return t;
  }
  // The chrome sphere on the white target, the painting taken down: the arm is calibrated
  // before the painting is hung, and the white card gives the sphere's limb a clean background.
  static TargetState Sphere(std::optional<Eigen::Vector3d> center_mm = std::nullopt) {
    TargetState t;
    t.sphere = true;
    t.white_target = true;
    t.painting = false;
    t.sphere_center_mm = center_mm;
    return t;
  }
  // An artefact of the verification, the painting taken down (the wall stays behind it).
  static TargetState Spheres(std::vector<Eigen::Vector3d> centres, double radius_mm) {
    TargetState t;
    t.painting = false;
    t.artefact_spheres = std::move(centres);
    t.artefact_sphere_radius_mm = radius_mm;
    return t;
  }
  static TargetState Flat(const Rigid3<frame::Rig, frame::Flat>& rig_from_flat,
                          std::array<double, 2> size_mm) {
    TargetState t;
    t.painting = false;
    t.flat = rig_from_flat;
    t.flat_size_mm = size_mm;
    return t;
  }
};

struct RenderStats {
  uint64_t rays = 0;  // primary and shadow rays traced
  double seconds = 0;
  double rays_per_second() const { return seconds > 0 ? rays / seconds : 0; }
};

// What a scene lit by the projector alone (the lamp contributing nothing) sends the camera, per
// camera sample: the projector pixel it sees and its radiance per unit of that pixel's emission,
// where nothing stands between them; and the ambient's share. The scene is linear in the
// projector's emission, so a pattern's radiance is these taps' sum (RenderThrough), the same as
// RenderRadiance's up to float rounding, without tracing a ray.
struct ProjectorTransport {
  struct Tap {
    float u, v;    // projector pixel
    float rgb[3];  // radiance per unit emission, divided by the samples a pixel
  };
  Image<float> ambient;         // a pixel's mean radiance with the projector dark, RGB
  std::vector<uint32_t> first;  // pixel p's taps are taps[first[p]] to taps[first[p + 1]]
  std::vector<Tap> taps;
  size_t bytes() const {
    return ambient.bytes() + first.size() * sizeof(uint32_t) + taps.size() * sizeof(Tap);
  }
};

class CaptureRenderer {
 public:
  static Result<std::unique_ptr<CaptureRenderer>> Create(const SimRigOptions& rig,
                                                         std::shared_ptr<const Painting> painting);
  ~CaptureRenderer();
  CaptureRenderer(const CaptureRenderer&) = delete;
  CaptureRenderer& operator=(const CaptureRenderer&) = delete;

  Status SetTargets(const TargetState& targets);
  const TargetState& targets() const;

  // Mean radiance (W m^-2 sr^-1) over each pixel's stratified samples, RGB. `sample_key` seeds
  // the jitter, i.e. where in each pixel the samples lie (same key, same positions).
  Image<float> RenderRadiance(const Lighting& lighting, uint64_t sample_key,
                              RenderStats* stats = nullptr) const;
  // The scene's transport from the projector, at the same sample positions as RenderRadiance
  // with `sample_key` (one render's rays), under `ambient_irradiance` and no lamp.
  ProjectorTransport TraceProjectorTransport(double ambient_irradiance, uint64_t sample_key,
                                             RenderStats* stats = nullptr) const;

  const SimRigOptions& rig() const;
  const Painting& painting() const;
  // The truth a scan is measured against, per camera pixel (see TruePoints).
  TruePoints RenderTruePoints() const;
  // The calibration of the simulated rig, exact.
  RigCalibration TrueCalibration() const;

  const PinholeCamera<frame::Camera>& camera() const;
  const PinholeCamera<frame::Projector>& projector() const;
  const Rigid3<frame::Rig, frame::Camera>& rig_from_camera() const;
  const Rigid3<frame::Rig, frame::Projector>& rig_from_projector() const;
  const Rigid3<frame::Rig, frame::Canvas>& rig_from_canvas() const;
  // The board's texture (albedo, one channel) and its size in mm, for the calibration work.
  const Image<float>& board_texture() const;
  double board_width_mm() const;
  double board_height_mm() const;

 private:
  struct Impl;
  explicit CaptureRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The radiance of `transport`'s scene with the projector showing `emission` (nullptr: dark).
Image<float> RenderThrough(const ProjectorTransport& transport, const Image<float>* emission);

// The projector's emitted light for an 8-bit pattern: gamma, black level, defocus blur.
Image<float> ProjectorEmission(ConstImageView<uint8_t> pattern,
                               const SimProjectorOptions& projector);

// The sensor: radiance -> electrons (shot noise) -> read noise -> full well -> gain -> optional
// gamma -> range clipping and quantisation. Mono sensors average R, G and B. 8-bit output
// gives u8 pixels, deeper output u16 holding `bit_depth` bits. `noise_key` seeds the noise.
AnyImage Expose(const Image<float>& radiance, const SensorOptions& sensor, double exposure_us,
                double gain_db, uint64_t noise_key);

}  // namespace toile::sim
