// Geometry with named frames. A point or direction carries its frame in its type, and a rigid
// transform carries both of its frames: Rigid3<World, Camera> is `world_from_camera`, it maps
// Point3<Camera> to Point3<World>, composes only with a Rigid3<Camera, X>, and inverts to
// Rigid3<Camera, World>. Mixing frames is a compile error, not a silent bug.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string_view>

namespace toile {

// The frames of the rig. Each is an empty tag with its name for logs and files.
namespace frame {
#define TOILE_DEFINE_FRAME(Name, text)              \
  struct Name {                                     \
    static constexpr std::string_view kName = text; \
  }
TOILE_DEFINE_FRAME(World, "world");          // the rig's fixed reference (the canvas table)
TOILE_DEFINE_FRAME(Rig, "rig");              // the mechanical frame the arm and mounts refer to
TOILE_DEFINE_FRAME(Camera, "camera");        // OpenCV camera: x right, y down, z forward (mm)
TOILE_DEFINE_FRAME(Projector, "projector");  // the projector as an inverse camera (mm)
TOILE_DEFINE_FRAME(Arm, "arm");              // the light arm's pivot frame
TOILE_DEFINE_FRAME(Canvas, "canvas");        // u, v on the canvas plane, z = height (mm)
TOILE_DEFINE_FRAME(Board, "board");          // a calibration board
TOILE_DEFINE_FRAME(Flat, "flat");            // an optical flat: its face is z = 0
TOILE_DEFINE_FRAME(Tangent, "tangent");      // a texel's shading frame: z along the normal
TOILE_DEFINE_FRAME(View, "view");  // the camera moved to another viewpoint (OpenCV axes, mm)
#undef TOILE_DEFINE_FRAME
}  // namespace frame

template <typename Frame>
struct Point3 {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();

  Point3() = default;
  explicit Point3(const Eigen::Vector3d& v) : xyz(v) {}
  Point3(double x, double y, double z) : xyz(x, y, z) {}
  double x() const { return xyz.x(); }
  double y() const { return xyz.y(); }
  double z() const { return xyz.z(); }
};

// A free vector (a direction or a displacement): transforms rotate it but do not translate it.
template <typename Frame>
struct Vector3 {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();

  Vector3() = default;
  explicit Vector3(const Eigen::Vector3d& v) : xyz(v) {}
  Vector3(double x, double y, double z) : xyz(x, y, z) {}
  double x() const { return xyz.x(); }
  double y() const { return xyz.y(); }
  double z() const { return xyz.z(); }
  double norm() const { return xyz.norm(); }
  Vector3 normalized() const { return Vector3(xyz.normalized()); }
};

template <typename F>
Vector3<F> operator-(const Point3<F>& a, const Point3<F>& b) {
  return Vector3<F>(a.xyz - b.xyz);
}
template <typename F>
Point3<F> operator+(const Point3<F>& p, const Vector3<F>& v) {
  return Point3<F>(p.xyz + v.xyz);
}
template <typename F>
Point3<F> operator-(const Point3<F>& p, const Vector3<F>& v) {
  return Point3<F>(p.xyz - v.xyz);
}
template <typename F>
Vector3<F> operator+(const Vector3<F>& a, const Vector3<F>& b) {
  return Vector3<F>(a.xyz + b.xyz);
}
template <typename F>
Vector3<F> operator*(double s, const Vector3<F>& v) {
  return Vector3<F>(s * v.xyz);
}
template <typename F>
double Dot(const Vector3<F>& a, const Vector3<F>& b) {
  return a.xyz.dot(b.xyz);
}
template <typename F>
Vector3<F> Cross(const Vector3<F>& a, const Vector3<F>& b) {
  return Vector3<F>(a.xyz.cross(b.xyz));
}
template <typename F>
double Distance(const Point3<F>& a, const Point3<F>& b) {
  return (a.xyz - b.xyz).norm();
}

// A ray in frame F: origin + t * direction, direction of unit length.
template <typename F>
struct Ray3 {
  Point3<F> origin;
  Vector3<F> direction;
  Point3<F> At(double t) const { return origin + t * direction; }
};

// A rigid motion taking coordinates in From to coordinates in To: p_to = R p_from + t.
template <typename To, typename From>
class Rigid3 {
 public:
  Rigid3() = default;
  Rigid3(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
      : rotation_(rotation.normalized()), translation_(translation) {}
  Rigid3(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation)
      : rotation_(Eigen::Quaterniond(rotation).normalized()), translation_(translation) {}

  static Rigid3 Identity() { return Rigid3(); }
  // From an OpenCV rotation vector (axis * angle, radians) and translation, as
  // cv::solvePnP/cv::calibrateCamera return them for To_from_From.
  static Rigid3 FromRodrigues(const Eigen::Vector3d& rvec, const Eigen::Vector3d& tvec) {
    const double angle = rvec.norm();
    Eigen::Quaterniond q = angle < 1e-300
                               ? Eigen::Quaterniond::Identity()
                               : Eigen::Quaterniond(Eigen::AngleAxisd(angle, rvec / angle));
    return Rigid3(q, tvec);
  }
  static Rigid3 FromMatrix(const Eigen::Matrix4d& m) {
    return Rigid3(Eigen::Matrix3d(m.topLeftCorner<3, 3>()),
                  Eigen::Vector3d(m.topRightCorner<3, 1>()));
  }

  const Eigen::Quaterniond& rotation() const { return rotation_; }
  Eigen::Matrix3d rotation_matrix() const { return rotation_.toRotationMatrix(); }
  const Eigen::Vector3d& translation() const { return translation_; }
  Eigen::Vector3d rodrigues() const {
    Eigen::AngleAxisd aa(rotation_);
    return aa.axis() * aa.angle();
  }
  Eigen::Matrix4d matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rotation_matrix();
    m.topRightCorner<3, 1>() = translation_;
    return m;
  }

  Point3<To> operator*(const Point3<From>& p) const {
    return Point3<To>(rotation_ * p.xyz + translation_);
  }
  Vector3<To> operator*(const Vector3<From>& v) const { return Vector3<To>(rotation_ * v.xyz); }
  Ray3<To> operator*(const Ray3<From>& r) const { return {*this * r.origin, *this * r.direction}; }

  // to_from_inner = to_from_from * from_from_inner
  template <typename Inner>
  Rigid3<To, Inner> operator*(const Rigid3<From, Inner>& from_from_inner) const {
    return Rigid3<To, Inner>(rotation_ * from_from_inner.rotation(),
                             rotation_ * from_from_inner.translation() + translation_);
  }

  Rigid3<From, To> Inverse() const {
    Eigen::Quaterniond inverse = rotation_.conjugate();
    return Rigid3<From, To>(inverse, -(inverse * translation_));
  }

  // The position of From's origin, in To.
  Point3<To> origin() const { return Point3<To>(translation_); }

 private:
  Eigen::Quaterniond rotation_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
};

// Angle in radians between the rotations of two transforms of the same frames.
template <typename To, typename From>
double RotationAngle(const Rigid3<To, From>& a, const Rigid3<To, From>& b) {
  return a.rotation().angularDistance(b.rotation());
}

// Translation distance between two transforms of the same frames.
template <typename To, typename From>
double TranslationDistance(const Rigid3<To, From>& a, const Rigid3<To, From>& b) {
  return (a.translation() - b.translation()).norm();
}

// Unit direction from an azimuth (from +x towards +y) and an elevation above the xy plane,
// both in degrees: the convention of the light arm and of RTI light files.
template <typename F>
Vector3<F> DirectionFromAzimuthElevation(double azimuth_deg, double elevation_deg) {
  const double az = azimuth_deg * M_PI / 180.0;
  const double el = elevation_deg * M_PI / 180.0;
  return Vector3<F>(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

}  // namespace toile
