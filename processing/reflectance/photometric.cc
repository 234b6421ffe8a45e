#include "toile/processing/reflectance/photometric.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

namespace toile::processing {

Status PhotometricNormalOptions::Validate() const {
  return Check()
      .InRange("min_samples", min_samples, 3, 10000)
      .InRange("robust_rounds", robust_rounds, 1, 50)
      .Positive("loss_scale", loss_scale)
      .InRange("max_specular_fraction", max_specular_fraction, 0.0, 1.0)
      .InRange("min_conditioning", min_conditioning, 0.0, 1.0)
      .Done();
}

std::optional<PhotometricNormal> EstimatePhotometricNormal(
    const ShadingSamples& samples, const PhotometricNormalOptions& options) {
  std::vector<int> used;
  used.reserve(samples.shading.size());
  for (size_t i = 0; i < samples.shading.size(); ++i) {
    if (!std::isfinite(samples.shading[i])) continue;
    if (!samples.specular_fraction.empty() &&
        !(samples.specular_fraction[i] <= options.max_specular_fraction))
      continue;
    used.push_back(int(i));
  }
  if (int(used.size()) < options.min_samples) return std::nullopt;
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (int i : used) {
    const Eigen::Vector3d l = samples.to_lamp[size_t(i)].cast<double>();
    spread += l * l.transpose();
  }
  spread /= double(used.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> spread_eigen;
  spread_eigen.computeDirect(spread, Eigen::EigenvaluesOnly);  // the closed form of a 3 x 3
  if (spread_eigen.eigenvalues()(0) < options.min_conditioning) return std::nullopt;

  std::vector<double> weight(used.size(), 1.0);
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (int round = 0; round < options.robust_rounds; ++round) {
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    int count = 0;
    for (size_t u = 0; u < used.size(); ++u) {
      if (weight[u] <= 0) continue;
      const Eigen::Vector3d l = samples.to_lamp[size_t(used[u])].cast<double>();
      a += weight[u] * l * l.transpose();
      b += weight[u] * double(samples.shading[size_t(used[u])]) * l;
      ++count;
    }
    if (count < options.min_samples) return std::nullopt;
    Eigen::LDLT<Eigen::Matrix3d> solve(a);
    if (solve.info() != Eigen::Success || !solve.isPositive()) return std::nullopt;
    g = solve.solve(b);
    const double albedo = g.norm();
    if (!(albedo > 0) || !g.allFinite()) return std::nullopt;
    // Huber's weights for the next round; a lamp the estimate puts below the horizon is no
    // evidence of Lambert's law (an attached shadow's foot).
    const double scale = options.loss_scale * albedo;
    for (size_t u = 0; u < used.size(); ++u) {
      const Eigen::Vector3d l = samples.to_lamp[size_t(used[u])].cast<double>();
      const double predicted = g.dot(l);
      const double r = std::abs(double(samples.shading[size_t(used[u])]) - predicted);
      weight[u] = predicted <= 0 ? 0 : r <= scale ? 1 : scale / r;
    }
  }
  PhotometricNormal out;
  out.albedo = float(g.norm());
  out.normal = (g / g.norm()).cast<float>();
  for (double w : weight) out.samples += w > 0;
  return out;
}

}  // namespace toile::processing
