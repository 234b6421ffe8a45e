#include "toile/core/calibration.h"

#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>

#include "toile/core/files.h"
#include "toile/core/validate.h"

namespace toile {
namespace {

void WriteIntrinsics(cv::FileStorage& fs, const std::string& name, const PinholeIntrinsics& k) {
  fs << name << "{";
  fs << "width" << k.width << "height" << k.height;
  cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const auto d = k.distortion.AsArray();
  cv::Mat D = (cv::Mat_<double>(1, 5) << d[0], d[1], d[2], d[3], d[4]);
  fs << "camera_matrix" << K << "distortion_coefficients" << D;
  fs << "}";
}

// A small matrix of the file: its rows x cols checked against what the data holds before
// OpenCV allocates for them (a lying header asked for 16 GiB; found by fuzzing). Leaves `out`
// empty when the node is not such a matrix.
void ReadSmallMatrix(const cv::FileNode& node, cv::Mat& out, int max_elements = 64) {
  out.release();
  if (node.empty() || !node.isMap()) return;
  const cv::FileNode rows = node["rows"], cols = node["cols"], data = node["data"];
  if (!rows.isInt() || !cols.isInt() || !data.isSeq()) return;
  const int r = int(rows), c = int(cols);
  if (r < 1 || c < 1 || r > max_elements || c > max_elements || r * c > max_elements ||
      data.size() != size_t(r) * size_t(c))
    return;
  node >> out;
}

Result<PinholeIntrinsics> ReadIntrinsics(const cv::FileNode& node, const std::string& where,
                                         const std::string& name) {
  if (node.empty() || !node.isMap())
    return MakeError(ErrorCode::kNotFound, "{}: missing section '{}'", where, name);
  PinholeIntrinsics k;
  cv::Mat K, D;
  node["width"] >> k.width;
  node["height"] >> k.height;
  ReadSmallMatrix(node["camera_matrix"], K);
  ReadSmallMatrix(node["distortion_coefficients"], D);
  if (K.rows != 3 || K.cols != 3) {
    return MakeError(ErrorCode::kCorrupt, "{}: '{}.camera_matrix' must be a 3x3 matrix", where,
                     name);
  }
  if (D.total() != 5) {
    return MakeError(ErrorCode::kCorrupt,
                     "{}: '{}.distortion_coefficients' must hold 5 values (k1 k2 p1 p2 k3)", where,
                     name);
  }
  K.convertTo(K, CV_64F);
  D.convertTo(D, CV_64F);
  k.fx = K.at<double>(0, 0);
  k.fy = K.at<double>(1, 1);
  k.cx = K.at<double>(0, 2);
  k.cy = K.at<double>(1, 2);
  k.distortion = {D.at<double>(0), D.at<double>(1), D.at<double>(2), D.at<double>(3),
                  D.at<double>(4)};
  if (auto ok = k.Validate(); !ok) {
    return MakeError(ErrorCode::kInvalidArgument, "{}: {}.{}", where, name, ok.error().message());
  }
  return k;
}

// A number the section must hold.
Status ReadNumber(const cv::FileNode& section, const std::string& where, const char* name,
                  const char* key, double& out) {
  const cv::FileNode n = section[key];
  if (n.empty() || !(n.isReal() || n.isInt()))
    return MakeError(ErrorCode::kNotFound, "{}: '{}.{}' is missing or not a number", where, name,
                     key);
  n >> out;
  return Ok();
}

template <typename To, typename From>
void WritePose(cv::FileStorage& fs, const std::string& name, const Rigid3<To, From>& pose) {
  WriteTransform(fs, name, pose.rodrigues(), pose.translation());
}

template <typename To, typename From>
Result<Rigid3<To, From>> ReadPose(const cv::FileNode& node, const std::string& where,
                                  const std::string& name) {
  cv::Mat r, t;
  if (!node.empty()) {
    ReadSmallMatrix(node["rotation_vector"], r);
    ReadSmallMatrix(node["translation_mm"], t);
  }
  if (r.total() != 3 || t.total() != 3) {
    return MakeError(ErrorCode::kNotFound,
                     "{}: '{}' needs rotation_vector and translation_mm (3 values each)", where,
                     name);
  }
  r.convertTo(r, CV_64F);
  t.convertTo(t, CV_64F);
  return Rigid3<To, From>::FromRodrigues({r.at<double>(0), r.at<double>(1), r.at<double>(2)},
                                         {t.at<double>(0), t.at<double>(1), t.at<double>(2)});
}

void WriteArm(cv::FileStorage& fs, const ArmCalibration& arm) {
  fs << "arm"
     << "{";
  WritePose(fs, "camera_from_arm", arm.camera_from_arm);
  fs << "radius_mm" << arm.axes.radius_mm << "lamp_offset_mm" << arm.axes.lamp_offset_mm
     << "azimuth_offset_deg" << arm.axes.azimuth_offset_deg << "elevation_offset_deg"
     << arm.axes.elevation_offset_deg << "azimuth_scale" << arm.axes.azimuth_scale
     << "elevation_scale" << arm.axes.elevation_scale << "sphere_radius_mm" << arm.sphere_radius_mm
     << "rms_px" << arm.rms_px << "lamp_positions" << arm.lamp_positions << "highlights_rejected"
     << arm.highlights_rejected;
  fs << "spheres"
     << "[";
  for (const auto& s : arm.spheres) {
    fs << "{"
       << "center_mm"
       << (cv::Mat_<double>(3, 1) << s.center_mm.x(), s.center_mm.y(), s.center_mm.z())
       << "highlights" << s.highlights << "rms_px" << s.rms_px << "silhouette_rms_px"
       << s.silhouette_rms_px << "}";
  }
  fs << "]"
     << "}";
}

Result<ArmCalibration> ReadArm(const cv::FileNode& node, const std::string& where) {
  if (!node.isMap()) return MakeError(ErrorCode::kCorrupt, "{}: 'arm' must be a map", where);
  ArmCalibration arm;
  TOILE_ASSIGN_OR_RETURN(
      arm.camera_from_arm,
      (ReadPose<frame::Camera, frame::Arm>(node["camera_from_arm"], where, "arm.camera_from_arm")));
  auto number = [&](const char* key, double& out) {
    return ReadNumber(node, where, "arm", key, out);
  };
  TOILE_RETURN_IF_ERROR(number("radius_mm", arm.axes.radius_mm));
  TOILE_RETURN_IF_ERROR(number("lamp_offset_mm", arm.axes.lamp_offset_mm));
  TOILE_RETURN_IF_ERROR(number("azimuth_offset_deg", arm.axes.azimuth_offset_deg));
  TOILE_RETURN_IF_ERROR(number("elevation_offset_deg", arm.axes.elevation_offset_deg));
  TOILE_RETURN_IF_ERROR(number("azimuth_scale", arm.axes.azimuth_scale));
  TOILE_RETURN_IF_ERROR(number("elevation_scale", arm.axes.elevation_scale));
  node["sphere_radius_mm"] >> arm.sphere_radius_mm;
  node["rms_px"] >> arm.rms_px;
  node["lamp_positions"] >> arm.lamp_positions;
  node["highlights_rejected"] >> arm.highlights_rejected;
  const cv::FileNode spheres = node["spheres"];
  if (!spheres.empty() && spheres.isSeq()) {
    for (const auto& n : spheres) {
      ArmSphereFit fit;
      cv::Mat c;
      ReadSmallMatrix(n["center_mm"], c);
      if (c.total() == 3) {
        c.convertTo(c, CV_64F);
        fit.center_mm = {c.at<double>(0), c.at<double>(1), c.at<double>(2)};
      }
      n["highlights"] >> fit.highlights;
      n["rms_px"] >> fit.rms_px;
      n["silhouette_rms_px"] >> fit.silhouette_rms_px;
      arm.spheres.push_back(fit);
    }
  }
  return arm;
}

void WriteRadiometry(cv::FileStorage& fs, const RadiometricCalibration& r) {
  fs << "radiometry"
     << "{"
     << "dark_level_dn" << r.dark_level_dn << "full_scale_dn" << r.full_scale_dn << "gamma"
     << r.gamma << "response_rms_percent" << r.response_rms_percent << "lamp_scale"
     << (cv::Mat_<double>(1, 3) << r.lamp_scale[0], r.lamp_scale[1], r.lamp_scale[2])
     << "emission_exponent" << r.emission_exponent << "emission_exponent_fitted"
     << int(r.emission_exponent_fitted) << "lamp_intensity" << r.lamp_intensity
     << "setting_exponent" << r.setting_exponent << "setting_exponent_fitted"
     << int(r.setting_exponent_fitted) << "target_albedo" << r.target_albedo << "rms_percent"
     << r.rms_percent << "samples" << r.samples << "}";
}

Result<RadiometricCalibration> ReadRadiometry(const cv::FileNode& node, const std::string& where) {
  if (!node.isMap()) return MakeError(ErrorCode::kCorrupt, "{}: 'radiometry' must be a map", where);
  RadiometricCalibration r;
  auto number = [&](const char* key, double& out) {
    return ReadNumber(node, where, "radiometry", key, out);
  };
  TOILE_RETURN_IF_ERROR(number("dark_level_dn", r.dark_level_dn));
  TOILE_RETURN_IF_ERROR(number("full_scale_dn", r.full_scale_dn));
  TOILE_RETURN_IF_ERROR(number("gamma", r.gamma));
  TOILE_RETURN_IF_ERROR(number("emission_exponent", r.emission_exponent));
  TOILE_RETURN_IF_ERROR(number("lamp_intensity", r.lamp_intensity));
  TOILE_RETURN_IF_ERROR(number("setting_exponent", r.setting_exponent));
  cv::Mat scale;
  ReadSmallMatrix(node["lamp_scale"], scale);
  if (scale.total() != 3) {
    return MakeError(ErrorCode::kNotFound, "{}: 'radiometry.lamp_scale' needs 3 values (R, G, B)",
                     where);
  }
  scale.convertTo(scale, CV_64F);
  for (int c = 0; c < 3; ++c) r.lamp_scale[size_t(c)] = scale.at<double>(c);
  int fitted = 0;
  node["emission_exponent_fitted"] >> fitted;
  r.emission_exponent_fitted = fitted != 0;
  node["setting_exponent_fitted"] >> fitted;
  r.setting_exponent_fitted = fitted != 0;
  node["response_rms_percent"] >> r.response_rms_percent;
  node["target_albedo"] >> r.target_albedo;
  node["rms_percent"] >> r.rms_percent;
  node["samples"] >> r.samples;
  return r;
}

Result<std::vector<CalibrationView>> ReadViews(const cv::FileNode& views,
                                               const std::string& where) {
  if (!views.isSeq())
    return MakeError(ErrorCode::kCorrupt, "{}: 'views' must be a sequence", where);
  std::vector<CalibrationView> out;
  for (const auto& node : views) {
    CalibrationView v;
    node["pose"] >> v.pose;
    node["corners"] >> v.corners;
    node["projector_corners"] >> v.projector_corners;
    node["camera_rms_px"] >> v.camera_rms_px;
    node["projector_rms_px"] >> v.projector_rms_px;
    node["rejected"] >> v.rejected;
    out.push_back(std::move(v));
  }
  return out;
}

Result<HeldOutCheck> ReadHeldOut(const cv::FileNode& h, const std::string& where) {
  if (!h.isMap()) return MakeError(ErrorCode::kCorrupt, "{}: 'held_out' must be a mapping", where);
  HeldOutCheck held_out;
  h["camera_model"] >> held_out.camera_model;
  h["projector_model"] >> held_out.projector_model;
  h["folds"] >> held_out.folds;
  h["poses"] >> held_out.poses;
  h["points"] >> held_out.points;
  h["board_rms_um"] >> held_out.board_rms_um;
  h["scale_ppm"] >> held_out.scale_ppm;
  h["camera_focal_sigma_percent"] >> held_out.camera_focal_sigma_percent;
  h["camera_principal_point_sigma_px"] >> held_out.camera_principal_point_sigma_px;
  h["projector_focal_sigma_percent"] >> held_out.projector_focal_sigma_percent;
  h["projector_principal_point_sigma_px"] >> held_out.projector_principal_point_sigma_px;
  h["projector_from_camera_sigma_mm"] >> held_out.projector_from_camera_sigma_mm;
  h["projector_from_camera_sigma_deg"] >> held_out.projector_from_camera_sigma_deg;
  h["camera_field_reach"] >> held_out.camera_field_reach;
  h["projector_field_reach"] >> held_out.projector_field_reach;
  return held_out;
}

}  // namespace

void WriteTransform(cv::FileStorage& fs, const std::string& name, const Eigen::Vector3d& r,
                    const Eigen::Vector3d& t) {
  fs << name << "{";
  fs << "rotation_vector" << (cv::Mat_<double>(3, 1) << r.x(), r.y(), r.z());
  fs << "translation_mm" << (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
  fs << "}";
}

double RadiometricCalibration::Linear(double dn) const {
  const double range = full_scale_dn - dark_level_dn;
  const double n = std::max(0.0, (dn - dark_level_dn) / range);
  return gamma == 1 ? n * range : range * std::pow(n, gamma);
}

LinearResponse::LinearResponse(const RadiometricCalibration& radiometry) : radiometry_(radiometry) {
  const double range = radiometry.full_scale_dn - radiometry.dark_level_dn;
  exact_ = radiometry.gamma == 1 || !(range > 0);
  if (exact_) return;
  knots_per_dn_ = kKnots / range;
  first_knot_ = radiometry.gamma < 1 ? kExactKnots : 0;
  table_.resize(kKnots + 1);
  for (int i = 0; i <= kKnots; ++i)
    table_[size_t(i)] = radiometry.Linear(radiometry.dark_level_dn + i / knots_per_dn_);
}

Status RigCalibration::Validate() const {
  Check check;
  check.Nested("camera", camera.Validate());
  if (projector) check.Nested("projector", projector->Validate());
  check.That(projector.has_value() == projector_from_camera.has_value(), "projector_from_camera",
             "the projector's intrinsics and its pose go together");
  if (arm) {
    check.Positive("arm.radius_mm", arm->axes.radius_mm)
        .Positive("arm.azimuth_scale", arm->axes.azimuth_scale)
        .Positive("arm.elevation_scale", arm->axes.elevation_scale)
        .Positive("arm.sphere_radius_mm", arm->sphere_radius_mm);
  }
  if (radiometry) {
    check
        .That(radiometry->full_scale_dn > radiometry->dark_level_dn, "radiometry.full_scale_dn",
              "must be above dark_level_dn")
        .InRange("radiometry.gamma", radiometry->gamma, 0.2, 5.0)
        .Positive("radiometry.lamp_intensity", radiometry->lamp_intensity);
    for (double k : radiometry->lamp_scale) check.Positive("radiometry.lamp_scale", k);
  }
  return check.Done();
}

Status WriteCalibration(const std::filesystem::path& path, const RigCalibration& c) {
  TOILE_RETURN_IF_ERROR(c.Validate());
  try {
    cv::FileStorage fs(
        ".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    fs << "format"
       << "toile-calibration"
       << "format_version" << c.format_version << "source" << c.source;
    WriteIntrinsics(fs, "camera", c.camera);
    fs << "camera_rms_px" << c.camera_rms_px;
    if (c.has_projector()) {
      WriteIntrinsics(fs, "projector", *c.projector);
      WritePose(fs, "projector_from_camera", *c.projector_from_camera);
      fs << "projector_rms_px" << c.projector_rms_px;
      if (!c.projector_column_ripple_px.empty())
        fs << "projector_column_ripple_px" << c.projector_column_ripple_px;
    }
    if (!c.views.empty()) {
      fs << "views"
         << "[";
      for (const auto& v : c.views) {
        fs << "{"
           << "pose" << v.pose << "corners" << v.corners << "projector_corners"
           << v.projector_corners << "camera_rms_px" << v.camera_rms_px << "projector_rms_px"
           << v.projector_rms_px << "rejected" << v.rejected << "}";
      }
      fs << "]";
    }
    if (c.held_out) {
      const HeldOutCheck& h = *c.held_out;
      fs << "held_out"
         << "{"
         << "camera_model" << h.camera_model << "projector_model" << h.projector_model << "folds"
         << h.folds << "poses" << h.poses << "points" << h.points << "board_rms_um"
         << h.board_rms_um << "scale_ppm" << h.scale_ppm << "camera_focal_sigma_percent"
         << h.camera_focal_sigma_percent << "camera_principal_point_sigma_px"
         << h.camera_principal_point_sigma_px << "projector_focal_sigma_percent"
         << h.projector_focal_sigma_percent << "projector_principal_point_sigma_px"
         << h.projector_principal_point_sigma_px << "projector_from_camera_sigma_mm"
         << h.projector_from_camera_sigma_mm << "projector_from_camera_sigma_deg"
         << h.projector_from_camera_sigma_deg << "camera_field_reach" << h.camera_field_reach
         << "projector_field_reach" << h.projector_field_reach << "}";
    }
    if (c.arm) WriteArm(fs, *c.arm);
    if (c.radiometry) WriteRadiometry(fs, *c.radiometry);
    return WriteFileAtomic(path, fs.releaseAndGetString());
  } catch (const cv::Exception& e) {
    return MakeError(ErrorCode::kIo, "writing calibration '{}': {}", path.string(), e.what());
  }
}

double ColumnRipple(const std::vector<double>& ripple_px, double column) {
  const double f = column - std::floor(column);
  double error = 0;
  for (size_t h = 0; h + 1 < ripple_px.size(); h += 2) {
    const double angle = 2 * std::numbers::pi * double(h / 2 + 1) * f;
    error += ripple_px[h] * std::sin(angle) + ripple_px[h + 1] * std::cos(angle);
  }
  return error;
}

Result<RigCalibration> ReadCalibration(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(std::string text, ReadFileText(path));
  const std::string where = path.string();
  try {
    cv::FileStorage fs(
        text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened())
      return MakeError(ErrorCode::kCorrupt, "{}: not a YAML calibration file", where);
    std::string format;
    fs["format"] >> format;
    if (format != "toile-calibration") {
      return MakeError(ErrorCode::kCorrupt, "{}: key 'format' is '{}', not 'toile-calibration'",
                       where, format);
    }
    RigCalibration c;
    fs["format_version"] >> c.format_version;
    if (c.format_version < 1 || c.format_version > kCalibrationFormatVersion) {
      return MakeError(ErrorCode::kUnsupported, "{}: format_version {} is not supported (1 to {})",
                       where, c.format_version, kCalibrationFormatVersion);
    }
    fs["source"] >> c.source;
    TOILE_ASSIGN_OR_RETURN(c.camera, ReadIntrinsics(fs["camera"], where, "camera"));
    fs["camera_rms_px"] >> c.camera_rms_px;
    if (!fs["projector"].empty()) {
      TOILE_ASSIGN_OR_RETURN(c.projector, ReadIntrinsics(fs["projector"], where, "projector"));
      TOILE_ASSIGN_OR_RETURN(c.projector_from_camera,
                             (ReadPose<frame::Projector, frame::Camera>(
                                 fs["projector_from_camera"], where, "projector_from_camera")));
      fs["projector_rms_px"] >> c.projector_rms_px;
      if (const cv::FileNode ripple = fs["projector_column_ripple_px"]; !ripple.empty()) {
        if (!ripple.isSeq() || ripple.size() % 2 != 0)
          return MakeError(ErrorCode::kCorrupt,
                           "{}: 'projector_column_ripple_px' must be a sequence of sine and "
                           "cosine pairs",
                           where);
        ripple >> c.projector_column_ripple_px;
      }
    }
    if (const cv::FileNode views = fs["views"]; !views.empty()) {
      TOILE_ASSIGN_OR_RETURN(c.views, ReadViews(views, where));
    }
    if (const cv::FileNode h = fs["held_out"]; !h.empty()) {
      TOILE_ASSIGN_OR_RETURN(c.held_out, ReadHeldOut(h, where));
    }
    if (!fs["arm"].empty()) {
      TOILE_ASSIGN_OR_RETURN(c.arm, ReadArm(fs["arm"], where));
    }
    if (!fs["radiometry"].empty()) {
      TOILE_ASSIGN_OR_RETURN(c.radiometry, ReadRadiometry(fs["radiometry"], where));
    }
    return c;
  } catch (const std::exception& e) {
    // cv::Exception, and what OpenCV's YAML parser lets escape on malformed text (a
    // std::length_error; found by fuzzing).
    return MakeError(ErrorCode::kCorrupt, "{}: cannot parse calibration: {}", where, e.what());
  }
}

Result<Rigid3<frame::View, frame::Camera>> ReadViewPose(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(std::string text, ReadFileText(path));
  const std::string where = path.string();
  try {
    cv::FileStorage fs(
        text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    std::string format;
    if (fs.isOpened()) fs["format"] >> format;
    if (format != "toile-pose") {
      return MakeError(ErrorCode::kCorrupt,
                       "{}: not a pose file (key 'format' is '{}', not 'toile-pose'): write it "
                       "with `toile localise`",
                       where, format);
    }
    return ReadPose<frame::View, frame::Camera>(fs["view_from_camera"], where, "view_from_camera");
  } catch (const std::exception& e) {  // cv::Exception, and what OpenCV's parser lets escape
    return MakeError(ErrorCode::kCorrupt, "{}: not a YAML pose file ({})", where, e.what());
  }
}

}  // namespace toile
