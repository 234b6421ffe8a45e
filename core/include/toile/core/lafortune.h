// The reflectance model of the whole system, one definition shared by the simulator, the fit
// and the renderers: Lafortune et al. with one lobe (McAllister et al. 2002),
//
//   f_r(v, l) = rho_d + rho_s * max(0, Cx vx lx + Cy vy ly + Cz vz lz)^k
//
// with v (towards the viewer) and l (towards the light) unit vectors in the texel's tangent frame
// (z along the normal). f_r is a BRDF in 1/sr: a Lambertian surface of albedo a has rho_d = a / pi.
// The lobe's scale and rho_s are one degree of freedom ((s C . x)^k = s^k (C . x)^k): the
// gauge is Cz = 1, so that rho_s is the lobe's value where v and l meet at the normal, and
// Cx = Cy = -1 is a lobe about the mirror direction. Cx, Cy beyond -1 lift it towards grazing.
// Reflected radiance = f_r * irradiance, irradiance = I cos(theta_l) / d^2 for a point lamp.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cmath>

namespace toile {

struct LafortuneLobe {
  double cx = -1, cy = -1, cz = 1;  // -1, -1, 1: a mirror lobe (Phong-like); cz = 1: the gauge
  double k = 20;                    // the lobe exponent: ~5 matte paint to ~200 varnish
};

struct LafortuneMaterial {
  std::array<double, 3> rho_d{0.2, 0.2, 0.2};  // diffuse BRDF, RGB (1/sr)
  std::array<double, 3> rho_s{0.0, 0.0, 0.0};  // specular scale, RGB
  LafortuneLobe lobe;
};

// The texel's tangent frame for its unit normal n, canvas -> tangent: rows t (the canvas's x made
// orthogonal to n), b = n x t, and n.
template <typename T>
Eigen::Matrix<T, 3, 3> TangentFrame(const Eigen::Matrix<T, 3, 1>& n) {
  const Eigen::Matrix<T, 3, 1> t = (Eigen::Matrix<T, 3, 1>::UnitX() - n * n.x()).normalized();
  Eigen::Matrix<T, 3, 3> frame;
  frame.row(0) = t;
  frame.row(1) = n.cross(t);
  frame.row(2) = n;
  return frame;
}

// The lobe term max(0, C . (v * l))^k, templated for automatic differentiation.
template <typename T>
T LafortuneLobeTerm(const T& cx, const T& cy, const T& cz, const T& k, const T* v, const T* l) {
  using std::pow;
  const T dot = cx * v[0] * l[0] + cy * v[1] * l[1] + cz * v[2] * l[2];
  if (!(dot > T(0))) return T(0);
  return pow(dot, k);
}

// f_r for the three channels.
inline std::array<double, 3> LafortuneBrdfRgb(const LafortuneMaterial& m, const double* v,
                                              const double* l) {
  const double lobe = LafortuneLobeTerm(m.lobe.cx, m.lobe.cy, m.lobe.cz, m.lobe.k, v, l);
  return {m.rho_d[0] + m.rho_s[0] * lobe, m.rho_d[1] + m.rho_s[1] * lobe,
          m.rho_d[2] + m.rho_s[2] * lobe};
}

}  // namespace toile
