#include "lens_models.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <numbers>
#include <opencv2/calib3d.hpp>

#include "statistics.h"
#include "toile/core/log.h"

namespace toile::calibration {
namespace {

int Terms(const DistortionModel& m) { return m.radial_terms + (m.tangential ? 2 : 0); }

// Every model the selection tries, simplest first.
std::vector<DistortionModel> Candidates() {
  std::vector<DistortionModel> out;
  for (int radial = 1; radial <= 3; ++radial)
    for (bool tangential : {false, true}) out.push_back({radial, tangential});
  std::stable_sort(out.begin(), out.end(), [](const DistortionModel& a, const DistortionModel& b) {
    return Terms(a) < Terms(b);
  });
  return out;
}

enum class Device { kCamera, kProjector };

double Mean(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x;
  return sum / double(std::max<size_t>(1, v.size()));
}

std::vector<double> Deviations(const std::vector<double>& v) {
  const double mean = Mean(v);
  std::vector<double> out;
  for (double x : v) out.push_back(x - mean);
  return out;
}

// The delete-a-group jackknife's standard deviation from each fold's estimate's deviation from
// their mean: sqrt((F - 1) / F * sum of squares).
double Jackknife(const std::vector<double>& deviations) {
  double squares = 0;
  for (double d : deviations) squares += d * d;
  const double folds = double(deviations.size());
  return folds < 2 ? 0 : std::sqrt((folds - 1) / folds * squares);
}

// One device fitted on the views outside a fold: its intrinsics, per view it kept
// device_from_board, and the fold's own views reprojected (each pose found again with those
// intrinsics): the sum of their squared residuals.
struct FoldFit {
  PinholeIntrinsics intrinsics;
  std::map<size_t, std::array<double, 6>> poses;
  double held_out_squares = 0;
  int held_out_corners = 0;
};

// The squared residuals of a view the intrinsics were not fitted on, its pose fitted alone.
std::optional<double> HeldOutSquares(const Correspondences& view, const PinholeIntrinsics& k) {
  const cv::Matx33d matrix(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const auto d = k.distortion.AsArray();
  const std::vector<double> distortion(d.begin(), d.end());
  cv::Mat rvec, tvec;
  if (view.points.size() < 6 ||
      !cv::solvePnP(view.points, view.pixels, matrix, distortion, rvec, tvec))
    return std::nullopt;
  std::vector<cv::Point2f> projected;
  cv::projectPoints(view.points, rvec, tvec, matrix, distortion, projected);
  double squares = 0;
  for (size_t m = 0; m < projected.size(); ++m) {
    const cv::Point2f e = projected[m] - view.pixels[m];
    squares += e.x * e.x + e.y * e.y;
  }
  return squares;
}

// The point nearest both rays: the camera's through its pixel, the projector's through its own
// (camera frame).
std::optional<Eigen::Vector3d> Triangulate(const PinholeIntrinsics& camera,
                                           const PinholeIntrinsics& projector,
                                           const Rigid3<frame::Projector, frame::Camera>& pfc,
                                           const cv::Point2f& camera_pixel,
                                           const cv::Point2f& projector_pixel) {
  const auto c = camera.PixelToNormalized({camera_pixel.x, camera_pixel.y});
  const auto p = projector.PixelToNormalized({projector_pixel.x, projector_pixel.y});
  if (!c || !p) return std::nullopt;
  const Eigen::Matrix3d r = pfc.rotation().toRotationMatrix().transpose();  // camera_from_projector
  const Eigen::Vector3d dc(c->x(), c->y(), 1), dp = r * Eigen::Vector3d(p->x(), p->y(), 1);
  const Eigen::Vector3d origin = -(r * pfc.translation());
  // s dc and origin + u dp closest: the normal equations of |s dc - origin - u dp|^2.
  const double a = dc.dot(dc), b = dc.dot(dp), e = dp.dot(dp);
  const double det = a * e - b * b;
  if (std::abs(det) < 1e-12 * a * e) return std::nullopt;
  const double s = (e * dc.dot(origin) - b * dp.dot(origin)) / det;
  const double u = (b * dc.dot(origin) - a * dp.dot(origin)) / det;
  return 0.5 * (s * dc + origin + u * dp);
}

// HeldOutCheck::camera_field_reach of one device's corners.
double FieldReach(const std::vector<JointView>& views, Device device, int width, int height) {
  const Eigen::Vector2d centre((width - 1) / 2.0, (height - 1) / 2.0);
  double reach = 0;
  for (const JointView& v : views)
    for (const cv::Point2f& p : device == Device::kCamera ? v.camera.pixels : v.projector.pixels)
      reach = std::max(reach, (Eigen::Vector2d(p.x, p.y) - centre).norm());
  return reach / centre.norm();
}

class CrossValidation {
 public:
  CrossValidation(const std::vector<JointView>& views, int cw, int ch, int pw, int ph,
                  const CalibrationOptions& options)
      : views_(views), cw_(cw), ch_(ch), pw_(pw), ph_(ph), options_(options) {
    folds_ = std::min<int>(options.lens_models.folds, int(views.size()));
  }

  // Every fold leaves at least min_views poses to fit on.
  bool Possible() const {
    const int largest_fold = (int(views_.size()) + folds_ - 1) / std::max(1, folds_);
    return folds_ >= 2 && int(views_.size()) - largest_fold >= options_.min_views;
  }

  // Fits every (device, model) on every fold, in parallel.
  void Prepare(const std::vector<std::pair<Device, DistortionModel>>& wanted) {
    struct Job {
      Device device;
      DistortionModel model;
      int fold;
    };
    std::vector<Job> jobs;
    for (const auto& [device, model] : wanted)
      for (int f = 0; f < folds_; ++f)
        if (!fits_.contains(Key(device, model, f))) jobs.push_back({device, model, f});
    std::vector<std::optional<FoldFit>> done(jobs.size());
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
      done[i] = Fit(jobs[i].device, jobs[i].model, jobs[i].fold);
    });
    for (size_t i = 0; i < jobs.size(); ++i)
      fits_[Key(jobs[i].device, jobs[i].model, jobs[i].fold)] = std::move(done[i]);
  }

  // A device's held-out reprojection RMS under a model (Prepare first), in pixels; nullopt
  // when a fold's fit failed.
  std::optional<double> Reprojection(Device device, const DistortionModel& model) const {
    double squares = 0;
    int corners = 0;
    for (int f = 0; f < folds_; ++f) {
      const auto& fit = fits_.at(Key(device, model, f));
      if (!fit) return std::nullopt;
      squares += fit->held_out_squares;
      corners += fit->held_out_corners;
    }
    if (corners == 0) return std::nullopt;
    return std::sqrt(squares / corners);
  }

  // The held-out board error of a pair of models (Prepare first); nullopt when a fold's fit
  // failed.
  std::optional<HeldOutCheck> Evaluate(const DistortionModel& camera_model,
                                       const DistortionModel& projector_model) const {
    double squares = 0;
    HeldOutCheck check;
    std::vector<double> scales;
    for (int f = 0; f < folds_; ++f) {
      const auto& cam = fits_.at(Key(Device::kCamera, camera_model, f));
      const auto& proj = fits_.at(Key(Device::kProjector, projector_model, f));
      if (!cam || !proj) return std::nullopt;
      std::vector<Rigid3<frame::Camera, frame::Board>> cfb;
      std::vector<Rigid3<frame::Projector, frame::Board>> pfb;
      for (const auto& [view, pose] : cam->poses) {
        const auto other = proj->poses.find(view);
        if (other == proj->poses.end()) continue;
        cfb.push_back(PoseToRigid<frame::Camera, frame::Board>(pose));
        pfb.push_back(PoseToRigid<frame::Projector, frame::Board>(other->second));
      }
      if (cfb.empty()) return std::nullopt;
      const auto pfc = MeanProjectorFromCamera(cfb, pfb);
      for (size_t v = size_t(f); v < views_.size(); v += size_t(folds_)) {
        const JointView& view = views_[v];
        std::vector<Eigen::Vector3d> measured, board;
        for (size_t m = 0; m < view.camera.pixels.size(); ++m) {
          const auto x = Triangulate(cam->intrinsics, proj->intrinsics, pfc, view.camera.pixels[m],
                                     view.projector.pixels[m]);
          if (!x) continue;
          measured.push_back(*x);
          const cv::Point3f& b = view.camera.points[m];
          board.emplace_back(b.x, b.y, b.z);
        }
        if (measured.size() < 4) continue;
        const Eigen::Map<const Eigen::Matrix3Xd> from(measured[0].data(), 3,
                                                      Eigen::Index(measured.size())),
            to(board[0].data(), 3, Eigen::Index(board.size()));
        const Eigen::Matrix4d rigid = Eigen::umeyama(from, to, false);
        const Eigen::Matrix3Xd moved = (rigid.topLeftCorner<3, 3>() * from).colwise() +
                                       Eigen::Vector3d(rigid.topRightCorner<3, 1>());
        squares += (moved - to).colwise().squaredNorm().sum();
        check.points += int(measured.size());
        ++check.poses;
        const Eigen::Matrix4d similarity = Eigen::umeyama(from, to, true);
        scales.push_back(1e6 * (1 / std::cbrt(similarity.topLeftCorner<3, 3>().determinant()) - 1));
      }
    }
    if (check.points == 0) return std::nullopt;
    check.board_rms_um = 1000 * std::sqrt(squares / check.points);
    check.scale_ppm = Median(scales);
    check.camera_model = DescribeModel(camera_model);
    check.projector_model = DescribeModel(projector_model);
    check.folds = folds_;
    return check;
  }

 private:
  using FitKey = std::tuple<int, int, bool, int>;
  static FitKey Key(Device d, const DistortionModel& m, int fold) {
    return {int(d), m.radial_terms, m.tangential, fold};
  }

  std::optional<FoldFit> Fit(Device device, const DistortionModel& model, int fold) const {
    std::vector<Correspondences> train;
    std::vector<size_t> index;
    for (size_t v = 0; v < views_.size(); ++v) {
      if (int(v % size_t(folds_)) == fold) continue;
      train.push_back(device == Device::kCamera ? views_[v].camera : views_[v].projector);
      index.push_back(v);
    }
    const bool camera = device == Device::kCamera;
    auto fit = FitDevice(train, camera ? cw_ : pw_, camera ? ch_ : ph_, model, options_,
                         camera ? "camera" : "projector");
    if (!fit) return std::nullopt;
    FoldFit out{fit->intrinsics, {}, 0, 0};
    for (size_t u = 0; u < fit->used.size(); ++u) out.poses[index[fit->used[u]]] = fit->poses[u];
    for (size_t v = size_t(fold); v < views_.size(); v += size_t(folds_)) {
      const Correspondences& view = camera ? views_[v].camera : views_[v].projector;
      const auto squares = HeldOutSquares(view, fit->intrinsics);
      if (!squares) return std::nullopt;
      out.held_out_squares += *squares;
      out.held_out_corners += int(view.points.size());
    }
    return out;
  }

  const std::vector<JointView>& views_;
  int cw_, ch_, pw_, ph_;
  const CalibrationOptions& options_;
  int folds_ = 0;
  std::map<FitKey, std::optional<FoldFit>> fits_;
};

}  // namespace

std::string DescribeModel(const DistortionModel& model) {
  std::string out;
  for (int k = 1; k <= model.radial_terms; ++k)
    out += fmt::format("{}k{}", out.empty() ? "" : " ", k);
  if (model.tangential) out += out.empty() ? "p1 p2" : " p1 p2";
  return out.empty() ? "none" : out;
}

LensModels ChooseLensModels(const std::vector<JointView>& views, int camera_width,
                            int camera_height, int projector_width, int projector_height,
                            const CalibrationOptions& options) {
  auto log = Logger("calibration");
  LensModels chosen{options.camera_distortion, options.projector_distortion, std::nullopt};
  CrossValidation cv(views, camera_width, camera_height, projector_width, projector_height,
                     options);
  if (!cv.Possible()) {
    log->warn(
        "{} board poses: leaving {} folds out in turn would leave fewer than min_views ({}) to "
        "fit on; the lens models are the options' ({} / {}) and the calibration has no held-out "
        "figures",
        views.size(), options.lens_models.folds, options.min_views, DescribeModel(chosen.camera),
        DescribeModel(chosen.projector));
    return chosen;
  }
  const std::vector<DistortionModel> candidates =
      options.lens_models.select ? Candidates() : std::vector<DistortionModel>{};
  std::vector<std::pair<Device, DistortionModel>> wanted{{Device::kCamera, chosen.camera},
                                                         {Device::kProjector, chosen.projector}};
  for (const auto& c : candidates)
    for (Device d : {Device::kCamera, Device::kProjector}) wanted.emplace_back(d, c);
  cv.Prepare(wanted);
  // One device's model: the simplest whose held-out reprojection is within min_gain of the
  // best's.
  auto choose = [&](Device device) {
    std::vector<std::pair<DistortionModel, double>> scored;
    for (const auto& c : candidates)
      if (const auto rms = cv.Reprojection(device, c)) scored.emplace_back(c, *rms);
    if (scored.empty()) return;
    double best = scored[0].second;
    for (const auto& [m, rms] : scored) best = std::min(best, rms);
    const char* name = device == Device::kCamera ? "camera" : "projector";
    DistortionModel& model = device == Device::kCamera ? chosen.camera : chosen.projector;
    for (const auto& [m, rms] : scored) {
      if (rms <= best * (1 + options.lens_models.min_gain)) {
        model = m;
        break;
      }
    }
    std::string table;
    for (const auto& [m, rms] : scored)
      table += fmt::format("{}{}: {:.4f} px", table.empty() ? "" : "; ", DescribeModel(m), rms);
    log->info("{} lens model {} by the held-out reprojection ({})", name, DescribeModel(model),
              table);
    std::string fixed;
    for (int k = model.radial_terms + 1; k <= 3; ++k) fixed += fmt::format(" k{}", k);
    if (!model.tangential) fixed += " p1 p2";
    if (!fixed.empty())
      log->info(
          "{}:{} fixed at 0: the data cannot determine them (the board poses left out are "
          "measured less than {:.0f} % better with them)",
          name, fixed, 100 * options.lens_models.min_gain);
  };
  if (options.lens_models.select) {
    choose(Device::kCamera);
    choose(Device::kProjector);
  }
  const auto check = cv.Evaluate(chosen.camera, chosen.projector);
  if (!check) {
    log->warn(
        "the board poses, left out in {} folds, could not be measured by the rest (a fold's fit "
        "failed): the calibration has no held-out figures; capture more poses, tilted "
        "differently, filling the field",
        options.lens_models.folds);
    return chosen;
  }
  chosen.held_out = check;
  chosen.held_out->camera_field_reach =
      FieldReach(views, Device::kCamera, camera_width, camera_height);
  chosen.held_out->projector_field_reach =
      FieldReach(views, Device::kProjector, projector_width, projector_height);
  return chosen;
}

void SetJackknife(HeldOutCheck& check, const std::vector<FoldRig>& folds) {
  std::vector<Rigid3<frame::Projector, frame::Camera>> poses;
  for (const FoldRig& f : folds) poses.push_back(f.projector_from_camera);
  const auto mean = MeanPose(poses);
  std::vector<double> mm, deg;
  for (const auto& p : poses) {
    mm.push_back(TranslationDistance(p, mean));
    deg.push_back(RotationAngle(p, mean) * 180 / std::numbers::pi);
  }
  check.projector_from_camera_sigma_mm = Jackknife(mm);
  check.projector_from_camera_sigma_deg = Jackknife(deg);
  for (Device device : {Device::kCamera, Device::kProjector}) {
    std::vector<double> focal, cx, cy;
    for (const FoldRig& f : folds) {
      const PinholeIntrinsics& k = device == Device::kCamera ? f.camera : f.projector;
      focal.push_back(std::sqrt(k.fx * k.fy));
      cx.push_back(k.cx);
      cy.push_back(k.cy);
    }
    const double focal_percent = 100 * Jackknife(Deviations(focal)) / Mean(focal);
    const double principal_px = std::hypot(Jackknife(Deviations(cx)), Jackknife(Deviations(cy)));
    (device == Device::kCamera ? check.camera_focal_sigma_percent
                               : check.projector_focal_sigma_percent) = focal_percent;
    (device == Device::kCamera ? check.camera_principal_point_sigma_px
                               : check.projector_principal_point_sigma_px) = principal_px;
  }
}

void WarnWhereUndetermined(const HeldOutCheck& h, const LensModelSelection& limits) {
  auto log = Logger("calibration");
  log->info(
      "held out in turn ({} folds), {} board poses ({} corners) measure {:.1f} um RMS from the "
      "board, scale {:+.0f} ppm; the poses determine the camera's focal length to {:.3f} % and "
      "its principal point to {:.2f} px, the projector's to {:.3f} % and {:.2f} px, "
      "projector_from_camera to {:.3f} mm and {:.4f} deg (jackknife); the corners reach {:.0f} % "
      "and {:.0f} % of the way to the images' corners",
      h.folds, h.poses, h.points, h.board_rms_um, h.scale_ppm, h.camera_focal_sigma_percent,
      h.camera_principal_point_sigma_px, h.projector_focal_sigma_percent,
      h.projector_principal_point_sigma_px, h.projector_from_camera_sigma_mm,
      h.projector_from_camera_sigma_deg, 100 * h.camera_field_reach, 100 * h.projector_field_reach);
  // The camera's reach only: the projector's field is wider, and what the camera does not see of
  // it is never measured.
  if (h.camera_field_reach < limits.warn_field_reach)
    log->warn(
        "the board's corners reach {:.0f} % of the way to the camera's image corners (less than "
        "{:.0f} %): its lens's edge is extrapolated; add poses with the board in the corners of "
        "its field",
        100 * h.camera_field_reach, 100 * limits.warn_field_reach);
  for (const auto& [device, focal, principal] :
       {std::tuple{"camera", h.camera_focal_sigma_percent, h.camera_principal_point_sigma_px},
        {"projector", h.projector_focal_sigma_percent, h.projector_principal_point_sigma_px}}) {
    if (principal > limits.warn_principal_point_px)
      log->warn(
          "the board poses leave the {}'s principal point uncertain by {:.2f} px (more than "
          "{:.2f}): add poses towards the corners of its field, tilted 30 to 40 degrees",
          device, principal, limits.warn_principal_point_px);
    if (focal > limits.warn_focal_percent)
      log->warn(
          "the board poses leave the {}'s focal length, and with it the scale of depth, "
          "uncertain by {:.3f} % (more than {:.3f}): add poses tilted more steeply, nearer and "
          "farther",
          device, focal, limits.warn_focal_percent);
  }
  if (h.projector_from_camera_sigma_mm > limits.warn_projector_from_camera_mm)
    log->warn(
        "the board poses leave projector_from_camera uncertain by {:.3f} mm (more than {:.3f}): "
        "add poses over the whole measuring volume",
        h.projector_from_camera_sigma_mm, limits.warn_projector_from_camera_mm);
}

}  // namespace toile::calibration
