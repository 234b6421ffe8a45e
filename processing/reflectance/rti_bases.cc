#include "toile/processing/reflectance/rti_bases.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>

namespace toile::processing {
namespace {

using Terms = std::function<Eigen::VectorXd(const Eigen::Vector3d&)>;

// Hemispherical harmonics up to degree `order` - 1 (order^2 terms): the associated Legendre
// functions of 2 cos(theta) - 1, times cos(m phi) or sin(|m| phi). Their normalisation does not
// change a least-squares fit's predictions, so it is left out.
Terms HshTerms(int order) {
  return [order](const Eigen::Vector3d& l) {
    const double cos_theta = std::clamp(l.z(), 0.0, 1.0), phi = std::atan2(l.y(), l.x());
    const double x = 2 * cos_theta - 1;
    Eigen::VectorXd t(order * order);
    int j = 0;
    for (int degree = 0; degree < order; ++degree)
      for (int m = -degree; m <= degree; ++m) {
        const double p = std::assoc_legendre(unsigned(degree), unsigned(std::abs(m)), x);
        t(j++) = m > 0 ? p * std::cos(m * phi) : m < 0 ? p * std::sin(-m * phi) : p;
      }
    return t;
  };
}

// A least-squares basis: held-out values = T_held (A^T A)^-1 A^T x fitted values.
RtiBasis LeastSquares(std::string name, const Terms& terms,
                      const std::vector<Eigen::Vector3d>& fitted,
                      const std::vector<Eigen::Vector3d>& held_out) {
  const Eigen::Index size = terms(Eigen::Vector3d::UnitZ()).size();
  Eigen::MatrixXd a(Eigen::Index(fitted.size()), size), t(Eigen::Index(held_out.size()), size);
  for (size_t i = 0; i < fitted.size(); ++i) a.row(Eigen::Index(i)) = terms(fitted[i]).transpose();
  for (size_t i = 0; i < held_out.size(); ++i)
    t.row(Eigen::Index(i)) = terms(held_out[i]).transpose();
  // Through the pseudo-inverse: HSH4 has 16 terms, as many as a sparse capture's lights.
  return {std::move(name), "", int(size), t * a.completeOrthogonalDecomposition().pseudoInverse()};
}

double MeanNearestAngle(const std::vector<Eigen::Vector3d>& lights) {
  double sum = 0;
  for (size_t i = 0; i < lights.size(); ++i) {
    double nearest = M_PI;
    for (size_t j = 0; j < lights.size(); ++j)
      if (j != i)
        nearest = std::min(nearest, std::acos(std::clamp(lights[i].dot(lights[j]), -1.0, 1.0)));
    sum += nearest;
  }
  return lights.size() > 1 ? sum / double(lights.size()) : 1.0;
}

// Gaussian RBF interpolation of the fitted lights at each width.
std::vector<RtiBasis> Rbfs(const std::vector<Eigen::Vector3d>& fitted,
                           const std::vector<Eigen::Vector3d>& held_out) {
  const double spacing = MeanNearestAngle(fitted);
  const Eigen::Index n = Eigen::Index(fitted.size());
  std::vector<RtiBasis> out;
  for (double multiple : {0.5, 1.0, 2.0, 4.0}) {
    const double sigma = multiple * spacing;
    auto kernel = [sigma](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return std::exp(-(a - b).squaredNorm() / (2 * sigma * sigma));
    };
    Eigen::MatrixXd k(n, n), phi(Eigen::Index(held_out.size()), n);
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < n; ++j) k(i, j) = kernel(fitted[size_t(i)], fitted[size_t(j)]);
    for (size_t i = 0; i < held_out.size(); ++i)
      for (Eigen::Index j = 0; j < n; ++j)
        phi(Eigen::Index(i), j) = kernel(held_out[i], fitted[size_t(j)]);
    k.diagonal().array() += 1e-6;  // the wide kernels' matrix is near singular
    out.push_back({"RBF", fmt::format("sigma {:.3f} rad", sigma), int(n),
                   phi * k.ldlt().solve(Eigen::MatrixXd::Identity(n, n))});
  }
  return out;
}

}  // namespace

Eigen::VectorXd PtmTerms(const Eigen::Vector3d& l) {
  Eigen::VectorXd t(6);
  t << l.x() * l.x(), l.y() * l.y(), l.x() * l.y(), l.x(), l.y(), 1.0;
  return t;
}

std::vector<RtiBasis> RtiBases(const std::vector<Eigen::Vector3d>& fitted,
                               const std::vector<Eigen::Vector3d>& held_out) {
  std::vector<RtiBasis> out;
  out.push_back(LeastSquares("PTM", PtmTerms, fitted, held_out));
  for (int order = 2; order <= 4; ++order)
    out.push_back(LeastSquares(fmt::format("HSH{}", order), HshTerms(order), fitted, held_out));
  for (RtiBasis& rbf : Rbfs(fitted, held_out)) out.push_back(std::move(rbf));
  return out;
}

}  // namespace toile::processing
