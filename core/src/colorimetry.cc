#include "toile/core/colorimetry.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace toile {
namespace {

// CIE's exact L*a*b* constants (CIE 15:2004's 0.008856 and 903.3, as rationals).
constexpr double kEpsilon = 216.0 / 24389.0;
constexpr double kKappa = 24389.0 / 27.0;

double Degrees(double radians) { return radians * 180 / std::numbers::pi; }
double Radians(double degrees) { return degrees * std::numbers::pi / 180; }

double LabF(double t) { return t > kEpsilon ? std::cbrt(t) : (kKappa * t + 16) / 116; }
double LabFInverse(double f) {
  const double cube = f * f * f;
  return cube > kEpsilon ? cube : (116 * f - 16) / kKappa;
}

// The matrix from linear RGB to XYZ of primaries with chromaticities (x, y) and a white (Y = 1)
// that RGB = 1, 1, 1 reaches exactly.
Eigen::Matrix3d PrimariesToXyz(const double (&xy)[3][2], const Xyz& white) {
  Eigen::Matrix3d p;
  for (int i = 0; i < 3; ++i) {
    const double x = xy[i][0], y = xy[i][1];
    p.col(i) = Eigen::Vector3d(x / y, 1, (1 - x - y) / y);
  }
  const Eigen::Vector3d scale = p.inverse() * white;
  return p * scale.asDiagonal();
}

const Eigen::Matrix3d& SrgbToXyz() {
  static const double kRec709[3][2] = {{0.64, 0.33}, {0.30, 0.60}, {0.15, 0.06}};
  static const Eigen::Matrix3d m = PrimariesToXyz(kRec709, kWhiteD65);
  return m;
}

// Hue angle in degrees [0, 360), 0 for a neutral.
double HueDegrees(double a, double b) {
  if (a == 0 && b == 0) return 0;
  const double h = Degrees(std::atan2(b, a));
  return h < 0 ? h + 360 : h;
}

}  // namespace

Lab XyzToLab(const Xyz& xyz, const Xyz& white) {
  const double fx = LabF(xyz.x() / white.x()), fy = LabF(xyz.y() / white.y()),
               fz = LabF(xyz.z() / white.z());
  return Lab(116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz));
}

Xyz LabToXyz(const Lab& lab, const Xyz& white) {
  const double fy = (lab.x() + 16) / 116, fx = fy + lab.y() / 500, fz = fy - lab.z() / 200;
  const double y = lab.x() > kKappa * kEpsilon ? fy * fy * fy : lab.x() / kKappa;
  return Xyz(LabFInverse(fx) * white.x(), y * white.y(), LabFInverse(fz) * white.z());
}

Eigen::Vector3d LabToLch(const Lab& lab) {
  return {lab.x(), std::hypot(lab.y(), lab.z()), HueDegrees(lab.y(), lab.z())};
}

Xyz LinearSrgbToXyz(const Eigen::Vector3d& rgb) { return SrgbToXyz() * rgb; }

Eigen::Vector3d XyzToLinearSrgb(const Xyz& xyz) {
  static const Eigen::Matrix3d inverse = SrgbToXyz().inverse();
  return inverse * xyz;
}

double SrgbEncode(double linear) {
  linear = std::clamp(linear, 0.0, 1.0);
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1 / 2.4) - 0.055;
}

double SrgbDecode(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

Eigen::Matrix3d BradfordAdaptation(const Xyz& from, const Xyz& to) {
  Eigen::Matrix3d cone;  // XYZ -> Bradford's sharpened cone responses
  cone << 0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296;
  const Eigen::Vector3d gain = (cone * to).cwiseQuotient(cone * from);
  return cone.inverse() * gain.asDiagonal() * cone;
}

double DeltaE76(const Lab& a, const Lab& b) { return (a - b).norm(); }

double DeltaE2000(const Lab& a, const Lab& b, const DeltaE2000Weights& weights) {
  constexpr double k25To7 = 6103515625.0;  // 25^7
  const auto chroma_weight = [](double c) {
    const double c7 = std::pow(c, 7);
    return std::sqrt(c7 / (c7 + k25To7));
  };
  // a* stretched so that near-neutral colours' hue differences count as the eye sees them.
  const double mean_c = (std::hypot(a.y(), a.z()) + std::hypot(b.y(), b.z())) / 2;
  const double g = 0.5 * (1 - chroma_weight(mean_c));
  const double a1 = (1 + g) * a.y(), a2 = (1 + g) * b.y();
  const double c1 = std::hypot(a1, a.z()), c2 = std::hypot(a2, b.z());
  const double h1 = HueDegrees(a1, a.z()), h2 = HueDegrees(a2, b.z());

  const bool neutral = c1 * c2 == 0;
  double dh = neutral ? 0 : h2 - h1;
  if (dh > 180) dh -= 360;
  if (dh < -180) dh += 360;
  const double dl = b.x() - a.x(), dc = c2 - c1;
  const double dhue = 2 * std::sqrt(c1 * c2) * std::sin(Radians(dh / 2));

  const double mean_l = (a.x() + b.x()) / 2, mean_cp = (c1 + c2) / 2;
  double mean_h = h1 + h2;
  if (!neutral) {
    if (std::abs(h1 - h2) <= 180)
      mean_h /= 2;
    else
      mean_h = (mean_h < 360 ? mean_h + 360 : mean_h - 360) / 2;
  }
  const double t = 1 - 0.17 * std::cos(Radians(mean_h - 30)) +
                   0.24 * std::cos(Radians(2 * mean_h)) + 0.32 * std::cos(Radians(3 * mean_h + 6)) -
                   0.20 * std::cos(Radians(4 * mean_h - 63));
  const double l50 = (mean_l - 50) * (mean_l - 50);
  const double s_l = 1 + 0.015 * l50 / std::sqrt(20 + l50);
  const double s_c = 1 + 0.045 * mean_cp;
  const double s_h = 1 + 0.015 * mean_cp * t;
  // The rotation term: blue's hue and chroma differences interact.
  const double rotation = 30 * std::exp(-std::pow((mean_h - 275) / 25, 2));
  const double r_t = -std::sin(Radians(2 * rotation)) * 2 * chroma_weight(mean_cp);

  const double tl = dl / (weights.k_l * s_l), tc = dc / (weights.k_c * s_c),
               th = dhue / (weights.k_h * s_h);
  return std::sqrt(tl * tl + tc * tc + th * th + r_t * tc * th);
}

}  // namespace toile
