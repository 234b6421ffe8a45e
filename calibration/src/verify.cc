#include "toile/calibration/verify.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <numeric>

#include "statistics.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"
#include "toile/processing/colour_map.h"

namespace toile::calibration {
namespace {

constexpr double kDeg = std::numbers::pi / 180;
constexpr std::array<ArtefactKind, 3> kKinds{ArtefactKind::kSphere, ArtefactKind::kBallBar,
                                             ArtefactKind::kFlat};

// The points of one smooth surface of the map, with their pixels.
struct Surface {
  std::vector<Eigen::Vector3d> points;
  std::vector<int> pixels;  // y * width + x
  double median_depth = 0;
};

int Find(std::vector<int>& parent, int a) {
  while (parent[size_t(a)] != a) a = parent[size_t(a)] = parent[size_t(parent[size_t(a)])];
  return a;
}

Eigen::Vector3d PointAt(const processing::Map3D& map, int x, int y) {
  const float* p = map.xyz.view().pixel(x, y);
  return {p[0], p[1], p[2]};
}

// The map's smooth surfaces: valid pixels joined to their 4-neighbours nearer than max_step_mm,
// each surface without the pixels within edge_px of its edge (mixed pixels, the limb).
std::vector<Surface> SmoothSurfaces(const processing::Map3D& map, const VerifyOptions& options) {
  const int w = map.width(), h = map.height();
  std::vector<int> parent(size_t(w) * h, -1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (map.valid(x, y)) parent[size_t(y) * w + x] = y * w + x;
  auto join = [&](int x0, int y0, int x1, int y1) {
    if (!map.valid(x1, y1)) return;
    if ((PointAt(map, x0, y0) - PointAt(map, x1, y1)).norm() >= options.max_step_mm) return;
    const int a = Find(parent, y0 * w + x0), b = Find(parent, y1 * w + x1);
    if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!map.valid(x, y)) continue;
      if (x + 1 < w) join(x, y, x + 1, y);
      if (y + 1 < h) join(x, y, x, y + 1);
    }
  std::vector<int> label(parent.size(), -1);
  for (size_t i = 0; i < parent.size(); ++i)
    if (parent[i] >= 0) label[i] = Find(parent, int(i));
  // Interior pixels: every pixel within edge_px on the same surface.
  std::map<int, Surface> surfaces;
  const int e = options.edge_px;
  for (int y = e; y < h - e; ++y)
    for (int x = e; x < w - e; ++x) {
      const int l = label[size_t(y) * w + x];
      if (l < 0) continue;
      bool interior = true;
      for (int dy = -e; dy <= e && interior; ++dy)
        for (int dx = -e; dx <= e && interior; ++dx)
          interior = label[size_t(y + dy) * w + x + dx] == l;
      if (!interior) continue;
      Surface& s = surfaces[l];
      s.points.push_back(PointAt(map, x, y));
      s.pixels.push_back(y * w + x);
    }
  std::vector<Surface> out;
  for (auto& [l, s] : surfaces) {
    std::vector<double> z;
    z.reserve(s.points.size());
    for (const auto& p : s.points) z.push_back(p.z());
    s.median_depth = Median(std::move(z));
    out.push_back(std::move(s));
  }
  std::sort(out.begin(), out.end(),
            [](const Surface& a, const Surface& b) { return a.points.size() > b.points.size(); });
  return out;
}

struct Sphere {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 0;
  double Residual(const Eigen::Vector3d& p) const { return (p - centre).norm() - radius; }
};

// |p|^2 = 2 c.p + (r^2 - |c|^2), linear in c and the constant.
Sphere AlgebraicSphere(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
  Eigen::Vector4d b = Eigen::Vector4d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector4d row(2 * p.x(), 2 * p.y(), 2 * p.z(), 1);
    a += row * row.transpose();
    b += row * p.squaredNorm();
  }
  const Eigen::Vector4d s = a.fullPivLu().solve(b);
  Sphere out;
  out.centre = s.head<3>();
  out.radius = std::sqrt(std::max(0.0, s[3] + out.centre.squaredNorm()));
  return out;
}

// Geometric least squares (Gauss-Newton on the radial distances) from `start`.
Sphere FitSphere(const std::vector<Eigen::Vector3d>& points, Sphere s) {
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
    for (const auto& p : points) {
      const Eigen::Vector3d d = p - s.centre;
      const double n = d.norm();
      if (n <= 0) continue;
      const Eigen::Vector4d j(-d.x() / n, -d.y() / n, -d.z() / n, -1);
      jtj += j * j.transpose();
      jtr += j * (n - s.radius);
    }
    const Eigen::Vector4d step = jtj.ldlt().solve(-jtr);
    s.centre += step.head<3>();
    s.radius += step[3];
    if (step.norm() < 1e-9) break;
  }
  return s;
}

struct Plane {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  double Residual(const Eigen::Vector3d& p) const { return normal.dot(p - centroid); }
};

Plane FitPlane(const std::vector<Eigen::Vector3d>& points) {
  Plane out;
  for (const auto& p : points) out.centroid += p;
  out.centroid /= double(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& p : points) covariance += (p - out.centroid) * (p - out.centroid).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  out.normal = solver.eigenvectors().col(0);
  if (out.normal.dot(out.centroid) > 0) out.normal = -out.normal;  // towards the camera
  return out;
}

// The robust fit of a shape to `points` (the segmentation: points beyond outlier_sigmas robust
// sigmas of the fit are left out, three rounds), then the guideline's fit: the worst
// drop_fraction of the points kept dropped and the shape fitted again on the rest. `fit` fits
// the shape to points; `keep` says which of `points` the result was fitted on; `outliers` and
// `dropped` count what the segmentation and the drop left out.
template <typename Shape, typename FitFn>
Shape RobustFit(const std::vector<Eigen::Vector3d>& points, FitFn fit, const VerifyOptions& options,
                std::vector<bool>& keep, int& outliers, int& dropped) {
  keep.assign(points.size(), true);
  std::vector<Eigen::Vector3d> kept = points;
  Shape shape = fit(kept);
  for (int round = 0; round < 3; ++round) {
    std::vector<double> residuals;
    residuals.reserve(points.size());
    for (const Eigen::Vector3d& p : points) residuals.push_back(shape.Residual(p));
    const double centre = Median(residuals);
    std::vector<double> deviations;
    deviations.reserve(residuals.size());
    for (double r : residuals) deviations.push_back(std::abs(r - centre));
    const double sigma = std::max(1e-5, 1.4826 * Median(deviations));
    kept.clear();
    for (size_t i = 0; i < points.size(); ++i) {
      keep[i] = std::abs(residuals[i] - centre) <= options.outlier_sigmas * sigma;
      if (keep[i]) kept.push_back(points[i]);
    }
    if (kept.size() < 10) return shape;
    shape = fit(kept);
  }
  // The guideline's drop: the worst of the kept points by their residual.
  std::vector<size_t> order;
  for (size_t i = 0; i < points.size(); ++i)
    if (keep[i]) order.push_back(i);
  outliers = int(points.size() - order.size());
  dropped = int(std::floor(options.drop_fraction * double(order.size())));
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return std::abs(shape.Residual(points[a])) > std::abs(shape.Residual(points[b]));
  });
  for (int k = 0; k < dropped; ++k) keep[order[size_t(k)]] = false;
  kept.clear();
  for (size_t i = 0; i < points.size(); ++i)
    if (keep[i]) kept.push_back(points[i]);
  return fit(kept);
}

// The range and the RMS of the residuals of the points kept.
struct Spread {
  double range = 0, rms = 0;
};

template <typename Shape>
Spread SpreadOf(const Shape& shape, const std::vector<Eigen::Vector3d>& points,
                const std::vector<bool>& keep) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, squares = 0;
  size_t n = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (!keep[i]) continue;
    const double r = shape.Residual(points[i]);
    lo = std::min(lo, r);
    hi = std::max(hi, r);
    squares += r * r;
    ++n;
  }
  if (n == 0) return {};
  return {hi - lo, std::sqrt(squares / double(n))};
}

// The residual of each point kept, by pixel (y * width + x).
using Residuals = std::vector<std::pair<int, float>>;

template <typename Shape>
Residuals ResidualsOf(const Shape& shape, const Surface& surface, const std::vector<bool>& keep) {
  Residuals out;
  for (size_t i = 0; i < surface.points.size(); ++i)
    if (keep[i]) out.emplace_back(surface.pixels[i], float(shape.Residual(surface.points[i])));
  return out;
}

void Paint(const Residuals& residuals, Image<float>& image) {
  for (const auto& [pixel, r] : residuals) image(pixel % image.width(), pixel / image.width()) = r;
}

// Where the measuring volume ends: the depth range and both devices' images.
std::string OutsideTheVolume(const Eigen::Vector3d& point, const VerifyTolerances& tolerances,
                             const RigCalibration& calibration) {
  const auto& range = tolerances.depth_range_mm;
  if (point.z() < range[0] || point.z() > range[1])
    return fmt::format("at {:.1f} mm from the camera, outside the measuring volume ({:g}-{:g} mm)",
                       point.z(), range[0], range[1]);
  const auto in_camera = calibration.camera.Project(point);
  if (!in_camera || !calibration.camera.Contains(*in_camera)) return "outside the camera's image";
  if (calibration.has_projector()) {
    const Eigen::Vector3d q =
        (*calibration.projector_from_camera * Point3<frame::Camera>(point)).xyz;
    const auto in_projector = calibration.projector->Project(q);
    if (!in_projector || !calibration.projector->Contains(*in_projector))
      return "outside the projector's image";
  }
  return "";
}

// A sphere found on a surface, and its points' residuals.
struct FoundSphere {
  SphereFit fit;
  Residuals residuals;
};

// The sphere on one surface: fitted (free radius) on the points seen and lit at most
// max_incidence_deg off their normal, or nullopt when the surface is no sphere of about
// `diameter_mm` (within 10 %).
std::optional<FoundSphere> SphereOn(const Surface& surface, double diameter_mm,
                                    const Eigen::Vector3d& projector_centre,
                                    const VerifyOptions& options) {
  if (surface.points.size() < 20) return std::nullopt;
  const Sphere first = FitSphere(surface.points, AlgebraicSphere(surface.points));
  if (std::abs(2 * first.radius - diameter_mm) > 0.1 * diameter_mm) return std::nullopt;
  const double min_cos = std::cos(options.max_incidence_deg * kDeg);
  Surface seen;
  for (size_t i = 0; i < surface.points.size(); ++i) {
    const Eigen::Vector3d& p = surface.points[i];
    const Eigen::Vector3d n = (p - first.centre).normalized();
    if (n.dot(-p.normalized()) < min_cos || n.dot((projector_centre - p).normalized()) < min_cos)
      continue;
    seen.points.push_back(p);
    seen.pixels.push_back(surface.pixels[i]);
  }
  if (seen.points.size() < 20) return std::nullopt;
  FoundSphere out;
  std::vector<bool> keep;
  const auto fit = [&](const std::vector<Eigen::Vector3d>& p) { return FitSphere(p, first); };
  const Sphere s =
      RobustFit<Sphere>(seen.points, fit, options, keep, out.fit.outliers, out.fit.dropped);
  const Spread spread = SpreadOf(s, seen.points, keep);
  out.fit.centre = s.centre;
  out.fit.diameter_mm = 2 * s.radius;
  out.fit.form_mm = spread.range;
  out.fit.rms_mm = spread.rms;
  out.fit.points = int(std::count(keep.begin(), keep.end(), true));
  out.residuals = ResidualsOf(s, seen, keep);
  return out;
}

void MeasureSpheres(const std::vector<Surface>& surfaces, int expected, double diameter_mm,
                    const VerifyTolerances& tolerances, const RigCalibration& calibration,
                    const VerifyOptions& options, VerifyPosition& out) {
  Eigen::Vector3d projector_centre = Eigen::Vector3d::Zero();
  if (calibration.has_projector())
    projector_centre = calibration.projector_from_camera->Inverse().translation();
  std::vector<FoundSphere> found;
  for (const Surface& s : surfaces)
    if (auto sphere = SphereOn(s, diameter_mm, projector_centre, options))
      found.push_back(std::move(*sphere));
  std::sort(found.begin(), found.end(),
            [](const FoundSphere& a, const FoundSphere& b) { return a.fit.points > b.fit.points; });
  if (int(found.size()) < expected) {
    out.error = fmt::format(
        "{}: {} of the {} spheres of {:g} mm found among the points ({} surfaces): is the "
        "artefact in the field of view of both camera and projector?",
        out.Name(), found.size(), expected, diameter_mm, surfaces.size());
    return;
  }
  found.resize(size_t(expected));
  for (const FoundSphere& f : found) {
    out.spheres.push_back(f.fit);
    Paint(f.residuals, out.residual_mm);
  }
  for (const SphereFit& s : out.spheres) {
    const double image_px = s.diameter_mm * calibration.camera.fx / s.centre.z();
    if (image_px < options.min_sphere_px) {
      out.error = fmt::format(
          "{}: a sphere spans {:.0f} px in the image, fewer than min_sphere_px {:g}: bring it "
          "nearer or use a larger sphere",
          out.Name(), image_px, options.min_sphere_px);
      return;
    }
    if (const std::string outside = OutsideTheVolume(s.centre, tolerances, calibration);
        !outside.empty()) {
      out.error = fmt::format("{}: a sphere's centre is {}", out.Name(), outside);
      return;
    }
    if (s.points < options.min_points) {
      out.error = fmt::format("{}: a sphere is measured on {} points, fewer than min_points {}",
                              out.Name(), s.points, options.min_points);
      return;
    }
  }
}

void MeasureFlat(const std::vector<Surface>& surfaces, size_t valid,
                 const VerifyTolerances& tolerances, const RigCalibration& calibration,
                 const VerifyOptions& options, VerifyPosition& out) {
  // The flat stands in front of everything else: the nearest surface of a size.
  const Surface* nearest = nullptr;
  for (const Surface& s : surfaces) {
    if (s.points.size() < std::max<size_t>(20, valid / 50)) continue;
    if (!nearest || s.median_depth < nearest->median_depth) nearest = &s;
  }
  if (!nearest) {
    out.error = fmt::format("{}: no surface of a size among the {} points", out.Name(), valid);
    return;
  }
  PlaneFit fit;
  std::vector<bool> keep;
  const Plane p =
      RobustFit<Plane>(nearest->points, FitPlane, options, keep, fit.outliers, fit.dropped);
  const Spread spread = SpreadOf(p, nearest->points, keep);
  fit.centroid = p.centroid;
  fit.normal = p.normal;
  fit.flatness_mm = spread.range;
  fit.rms_mm = spread.rms;
  fit.points = int(std::count(keep.begin(), keep.end(), true));
  fit.angle_deg = std::acos(std::clamp(p.normal.dot(-p.centroid.normalized()), -1.0, 1.0)) / kDeg;
  Paint(ResidualsOf(p, *nearest, keep), out.residual_mm);
  out.plane = fit;
  if (fit.angle_deg > options.max_flat_angle_deg) {
    out.error = fmt::format(
        "{}: the flat is seen at {:.0f} degrees from its normal, beyond max_flat_angle_deg {:g} "
        "(grazing): tilt it towards the camera",
        out.Name(), fit.angle_deg, options.max_flat_angle_deg);
  } else if (const std::string outside = OutsideTheVolume(p.centroid, tolerances, calibration);
             !outside.empty()) {
    out.error = fmt::format("{}: the flat's centre is {}", out.Name(), outside);
  } else if (fit.points < options.min_points) {
    out.error = fmt::format("{}: the flat is measured on {} points, fewer than min_points {}",
                            out.Name(), fit.points, options.min_points);
  }
}

std::optional<ArtefactKind> KindNamed(std::string_view name) {
  for (ArtefactKind k : kKinds)
    if (ArtefactName(k) == name) return k;
  return std::nullopt;
}

template <typename T>
Result<T> ReadPart(const DescriptorDoc& stream, std::string_view key, const std::string& where) {
  if (!stream.configuration.contains(key))
    return MakeError(ErrorCode::kCorrupt, "{}: the verify stream does not describe its {}", where,
                     key);
  TOILE_ASSIGN_OR_RETURN(ConfigNode node,
                         ConfigNode::FromJson(stream.configuration[std::string(key)],
                                              fmt::format("{}, {}", where, key)));
  TOILE_ASSIGN_OR_RETURN(T value, ReadConfig<T>(node));
  TOILE_RETURN_IF_ERROR(value.Validate());
  return value;
}

void AddFigures(VerifyReport& report) {
  const VerifyTolerances& t = report.tolerances;
  VerifyFigure pf{"PF", 0, t.pf_um, 0, ""}, ps{"PS", 0, t.ps_um, 0, ""},
      sd{"SD", 0, t.sd_um, 0, ""}, f{"F", 0, t.f_um, 0, ""};
  auto worst = [](VerifyFigure& figure, double value, const VerifyPosition& p) {
    if (figure.positions++ == 0 || std::abs(value) > std::abs(figure.value_um)) {
      figure.value_um = value;
      figure.worst_position = p.Name();
    }
  };
  for (const VerifyPosition& p : report.positions) {
    if (!p.error.empty()) continue;
    switch (p.artefact) {
      case ArtefactKind::kSphere:
        worst(pf, p.pf_um, p);
        worst(ps, p.ps_um, p);
        break;
      case ArtefactKind::kBallBar:
        worst(sd, p.sd_um, p);
        break;
      case ArtefactKind::kFlat:
        worst(f, p.f_um, p);
        break;
    }
  }
  report.figures = {pf, ps, sd, f};
  if (sd.positions > 0) {
    double sum = 0;
    for (const VerifyPosition& p : report.positions)
      if (p.error.empty() && p.artefact == ArtefactKind::kBallBar) sum += p.sd_um;
    report.scale_ppm = 1e3 * sum / sd.positions / report.artefacts.ball_bar_length_mm;
  }
}

}  // namespace

Status VerifyOptions::Validate() const {
  return Check()
      .Nested("structured_light", structured_light.Validate())
      .Positive("max_step_mm", max_step_mm)
      .InRange("edge_px", edge_px, 0, 50)
      .InRange("max_incidence_deg", max_incidence_deg, 1.0, 90.0)
      .Positive("outlier_sigmas", outlier_sigmas)
      .InRange("drop_fraction", drop_fraction, 0.0, 0.003)
      .InRange("min_points", min_points, 10, 100000000)
      .Positive("min_sphere_px", min_sphere_px)
      .InRange("max_flat_angle_deg", max_flat_angle_deg, 1.0, 90.0)
      .Done();
}

std::string_view ArtefactName(ArtefactKind kind) {
  switch (kind) {
    case ArtefactKind::kSphere:
      return "sphere";
    case ArtefactKind::kBallBar:
      return "ballbar";
    case ArtefactKind::kFlat:
      return "flat";
  }
  return "";
}

std::string VerifyPosition::Name() const {
  static constexpr std::string_view kSpoken[] = {"probing sphere", "ball bar", "flat"};
  return fmt::format("{} position {}", kSpoken[int(artefact)], index + 1);
}

VerifyPosition MeasurePosition(const processing::Map3D& map, ArtefactKind artefact, int index,
                               const VerifyArtefacts& artefacts, const VerifyTolerances& tolerances,
                               const RigCalibration& calibration, const VerifyOptions& options) {
  VerifyPosition out;
  out.artefact = artefact;
  out.index = index;
  out.residual_mm = Image<float>(map.width(), map.height(), 1, std::nanf(""));
  const std::vector<Surface> surfaces = SmoothSurfaces(map, options);
  const size_t valid = map.ValidCount();
  if (valid < size_t(options.min_points)) {
    out.error = fmt::format("{}: {} points measured, fewer than min_points {}", out.Name(), valid,
                            options.min_points);
    return out;
  }
  const VerifyTolerances& t = tolerances;
  switch (artefact) {
    case ArtefactKind::kSphere:
      MeasureSpheres(surfaces, 1, artefacts.sphere_diameter_mm, t, calibration, options, out);
      if (out.error.empty()) {
        out.pf_um = 1000 * out.spheres[0].form_mm;
        out.ps_um = 1000 * (out.spheres[0].diameter_mm - artefacts.sphere_diameter_mm);
      }
      break;
    case ArtefactKind::kBallBar:
      MeasureSpheres(surfaces, 2, artefacts.ball_bar_sphere_diameter_mm, t, calibration, options,
                     out);
      if (out.error.empty())
        out.sd_um = 1000 * ((out.spheres[0].centre - out.spheres[1].centre).norm() -
                            artefacts.ball_bar_length_mm);
      break;
    case ArtefactKind::kFlat:
      MeasureFlat(surfaces, valid, t, calibration, options, out);
      if (out.error.empty()) out.f_um = 1000 * out.plane->flatness_mm;
      break;
  }
  return out;
}

Result<VerifyReport> Verify(const Recording& recording, const RigCalibration& calibration,
                            const VerifyOptions& options,
                            const std::function<void(int, int)>& progress, std::stop_token stop) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const std::string where = fmt::format("recording '{}'", recording.directory.string());
  const DescriptorDoc* stream = recording.FindStream("verify");
  if (!stream)
    return MakeError(ErrorCode::kNotFound,
                     "{}: no 'verify' stream: record the verification (toile sim scan --plan "
                     "verify, or toiled's verify plan)",
                     where);
  if (!calibration.has_projector())
    return MakeError(
        ErrorCode::kInvalidArgument,
        "the calibration has no projector: verify needs `toile calibrate projector`'s");
  VerifyReport report;
  TOILE_ASSIGN_OR_RETURN(report.artefacts, ReadPart<VerifyArtefacts>(*stream, "artefacts", where));
  TOILE_ASSIGN_OR_RETURN(report.tolerances,
                         ReadPart<VerifyTolerances>(*stream, "tolerances", where));
  // The positions the plan captured (its configuration), and those of them the recording holds.
  std::map<std::pair<ArtefactKind, int>, bool> held;
  const nlohmann::json planned = stream->configuration.value("positions", nlohmann::json());
  for (ArtefactKind k : kKinds) {
    int n = 0;
    if (planned.is_object() && planned.contains(ArtefactName(k)) &&
        planned[std::string(ArtefactName(k))].is_number_integer())
      n = planned[std::string(ArtefactName(k))].get<int>();
    for (int i = 0; i < std::clamp(n, 0, 1000); ++i) held[{k, i}] = false;
  }
  for (const EventDoc& e : recording.events) {
    if (e.stream != "verify") continue;
    const auto kind = KindNamed(e.data.value("artefact", ""));
    const int index = e.data.value("position_index", -1);
    if (!kind || index < 0)
      return MakeError(ErrorCode::kCorrupt,
                       "{}: frame '{}' names no artefact and position of the verification", where,
                       e.frame);
    held[{*kind, index}] = true;
  }
  if (options.quick)
    std::erase_if(held, [](const auto& h) {
      return h.first != std::pair{ArtefactKind::kBallBar, 0};
    });
  if (held.empty())
    return MakeError(ErrorCode::kNotFound, "{}: the verify stream holds no position", where);
  TOILE_ASSIGN_OR_RETURN(
      const processing::Triangulator triangulator,
      processing::Triangulator::Create(calibration, options.structured_light.triangulation));
  auto log = Logger("calibration.verify");
  int done = 0;
  for (const auto& [key, recorded] : held) {
    if (stop.stop_requested()) return MakeError(ErrorCode::kCancelled, "verification stopped");
    const auto [kind, index] = key;
    VerifyPosition p;
    p.artefact = kind;
    p.index = index;
    const std::string name(ArtefactName(kind));
    auto select = [&](const EventDoc& e) {
      return e.data.value("artefact", "") == name && e.data.value("position_index", -1) == index;
    };
    processing::Map3D map;
    if (!recorded) {
      p.error = fmt::format("{}: not in the recording (the scan stopped before it?)", p.Name());
    } else if (auto decoded = processing::DecodeStructuredLightStream(
                   recording, "verify", select, options.structured_light.decode);
               !decoded) {
      p.error = fmt::format("{}: {}", p.Name(), decoded.error().message());
    } else if (auto triangulated = triangulator.RunInto(decoded->per_exposure, map);
               !triangulated) {
      p.error = fmt::format("{}: {}", p.Name(), triangulated.error().message());
    } else {
      p = MeasurePosition(map, kind, index, report.artefacts, report.tolerances, calibration,
                          options);
    }
    if (p.error.empty())
      log->info("{}: PF {:.1f} PS {:+.1f} SD {:+.1f} F {:.1f} µm", p.Name(), p.pf_um, p.ps_um,
                p.sd_um, p.f_um);
    else
      log->warn("{}", p.error);
    report.positions.push_back(std::move(p));
    if (progress) progress(++done, int(held.size()));
  }
  AddFigures(report);
  return report;
}

bool VerifyReport::pass() const { return Failures().empty(); }

std::vector<std::string> VerifyReport::Failures() const {
  std::vector<std::string> out;
  for (const VerifyPosition& p : positions)
    if (!p.error.empty()) out.push_back(p.error);
  for (const VerifyFigure& f : figures)
    if (f.positions > 0 && !f.pass())
      out.push_back(
          fmt::format("{} {:+.1f} µm is beyond its maximum permissible error {:g} µm ({})", f.name,
                      f.value_um, f.mpe_um, f.worst_position));
  return out;
}

nlohmann::json VerifyReport::ToJson() const {
  nlohmann::json doc;
  doc["format"] = "toile-verify";
  doc["artefacts"] = toile::ToJson(artefacts);
  doc["tolerances"] = toile::ToJson(tolerances);
  doc["pass"] = pass();
  doc["failures"] = Failures();
  if (scale_ppm) doc["scale_ppm"] = *scale_ppm;
  for (const VerifyFigure& f : figures)
    doc["figures"][f.name] = {{"value_um", f.value_um},
                              {"mpe_um", f.mpe_um},
                              {"positions", f.positions},
                              {"worst_position", f.worst_position},
                              {"pass", f.pass()}};
  for (const VerifyPosition& p : positions) {
    nlohmann::json j{{"artefact", ArtefactName(p.artefact)},
                     {"index", p.index},
                     {"name", p.Name()},
                     {"error", p.error}};
    for (const SphereFit& s : p.spheres)
      j["spheres"].push_back({{"centre_mm", {s.centre.x(), s.centre.y(), s.centre.z()}},
                              {"diameter_mm", s.diameter_mm},
                              {"form_um", 1000 * s.form_mm},
                              {"rms_um", 1000 * s.rms_mm},
                              {"points", s.points},
                              {"outliers", s.outliers},
                              {"dropped", s.dropped}});
    if (p.plane)
      j["plane"] = {
          {"centroid_mm", {p.plane->centroid.x(), p.plane->centroid.y(), p.plane->centroid.z()}},
          {"normal", {p.plane->normal.x(), p.plane->normal.y(), p.plane->normal.z()}},
          {"flatness_um", 1000 * p.plane->flatness_mm},
          {"rms_um", 1000 * p.plane->rms_mm},
          {"angle_deg", p.plane->angle_deg},
          {"points", p.plane->points},
          {"outliers", p.plane->outliers},
          {"dropped", p.plane->dropped}};
    if (p.error.empty()) {
      if (p.artefact == ArtefactKind::kSphere) j["pf_um"] = p.pf_um, j["ps_um"] = p.ps_um;
      if (p.artefact == ArtefactKind::kBallBar) j["sd_um"] = p.sd_um;
      if (p.artefact == ArtefactKind::kFlat) j["f_um"] = p.f_um;
    }
    doc["positions"].push_back(j);
  }
  return doc;
}

std::string VerifyReport::Table() const {
  std::string out = fmt::format("{:<26} {:>8} {:>8} {:>8} {:>8} {:>8}\n", "position", "PF µm",
                                "PS µm", "SD µm", "F µm", "rms µm");
  for (const VerifyPosition& p : positions) {
    if (!p.error.empty()) {
      out += fmt::format("{:<26} not measured: {}\n", p.Name(), p.error);
      continue;
    }
    auto cell = [&](ArtefactKind k, double v) {
      return p.artefact == k ? fmt::format("{:+.1f}", v) : std::string("");
    };
    double rms = p.plane ? p.plane->rms_mm : 0;
    for (const SphereFit& s : p.spheres) rms = std::max(rms, s.rms_mm);
    out += fmt::format("{:<26} {:>8} {:>8} {:>8} {:>8} {:>8.1f}\n", p.Name(),
                       cell(ArtefactKind::kSphere, p.pf_um), cell(ArtefactKind::kSphere, p.ps_um),
                       cell(ArtefactKind::kBallBar, p.sd_um), cell(ArtefactKind::kFlat, p.f_um),
                       1000 * rms);
  }
  out += "\n";
  for (const VerifyFigure& f : figures) {
    if (f.positions == 0) {
      out += fmt::format("{:<3} not measured (no position of its artefact)\n", f.name);
      continue;
    }
    out += fmt::format("{:<3} {:+8.1f} µm  MPE {:g} µm  {}  (worst: {}; {} positions)\n", f.name,
                       f.value_um, f.mpe_um, f.pass() ? "pass" : "FAIL", f.worst_position,
                       f.positions);
  }
  if (scale_ppm)
    out += fmt::format("scale {:+.1f} ppm (the ball bar's mean length against its certificate)\n",
                       *scale_ppm);
  out += pass() ? "\nthe rig passes\n" : "\nthe rig FAILS\n";
  return out;
}

Status WriteVerifyReport(const VerifyReport& report, const std::filesystem::path& directory) {
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(directory / "report.json", report.ToJson().dump(2) + "\n"));
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(directory / "report.txt", report.Table()));
  for (const VerifyPosition& p : report.positions) {
    const Image<float>& r = p.residual_mm;
    // The key spans ± the MPE of the figure the residuals make: PF for spheres, F for the flat.
    const double mpe_mm =
        (p.artefact == ArtefactKind::kFlat ? report.tolerances.f_um : report.tolerances.pf_um) /
        1000;
    int x0 = r.width(), y0 = r.height(), x1 = -1, y1 = -1;
    for (int y = 0; y < r.height(); ++y)
      for (int x = 0; x < r.width(); ++x)
        if (std::isfinite(r(x, y))) {
          x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
        }
    if (x1 < 0) continue;  // nothing measured: the report says why
    const int m = 8;
    x0 = std::max(0, x0 - m), y0 = std::max(0, y0 - m);
    x1 = std::min(r.width() - 1, x1 + m), y1 = std::min(r.height() - 1, y1 + m);
    Image<float> level(x1 - x0 + 1, y1 - y0 + 1, 1, 0.f);
    Image<uint8_t> valid(level.width(), level.height(), 1, uint8_t(0));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        if (std::isfinite(r(x, y))) {
          level(x - x0, y - y0) = float(0.5 + 0.5 * r(x, y) / mpe_mm);
          valid(x - x0, y - y0) = 255;
        }
    const std::string key = fmt::format("{:g} um", 1000 * mpe_mm);
    const Image<uint8_t> figure = processing::WithColourBar(
        processing::TurboColours(level, valid),
        fmt::format("{}: residuals to the fitted {}", p.Name(),
                    p.artefact == ArtefactKind::kFlat ? "plane" : "spheres"),
        "-" + key, "+" + key);
    TOILE_RETURN_IF_ERROR(WriteImage(
        directory / fmt::format("residuals_{}{:02d}.png", ArtefactName(p.artefact), p.index),
        figure.view()));
  }
  return Ok();
}

}  // namespace toile::calibration
