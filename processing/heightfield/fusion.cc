#include "toile/processing/heightfield/fusion.h"

#include <Eigen/Geometry>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "toile/core/heightfield.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::processing {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

bool HasNormal(const Image<float>& n, int i, int j) { return std::isfinite(n(i, j, 2)); }
Eigen::Vector3f NormalAt(const Image<float>& n, int i, int j) {
  return {n(i, j, 0), n(i, j, 1), n(i, j, 2)};
}

// The field's normals averaged under a Gaussian of `sigma` texels over the texels that have one
// (normalised convolution), renormalised; NaN where none is near.
Image<float> SmoothNormals(const Image<float>& normals, double sigma) {
  const int w = normals.width(), h = normals.height();
  cv::Mat sum(h, w, CV_32FC3, cv::Scalar::all(0)), weight(h, w, CV_32F, cv::Scalar(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (!HasNormal(normals, i, j)) continue;
      sum.at<cv::Vec3f>(j, i) = {normals(i, j, 0), normals(i, j, 1), normals(i, j, 2)};
      weight.at<float>(j, i) = 1;
    }
  const cv::Size kernel(2 * int(std::ceil(3 * sigma)) + 1, 2 * int(std::ceil(3 * sigma)) + 1);
  cv::GaussianBlur(sum, sum, kernel, sigma, sigma, cv::BORDER_CONSTANT);
  cv::GaussianBlur(weight, weight, kernel, sigma, sigma, cv::BORDER_CONSTANT);
  Image<float> out(w, h, 3, kNaN);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const cv::Vec3f s = sum.at<cv::Vec3f>(j, i);
      const Eigen::Vector3f n(s[0], s[1], s[2]);
      if (weight.at<float>(j, i) < 1e-3f || n.norm() < 1e-6f) continue;
      const Eigen::Vector3f u = n.normalized();
      for (int c = 0; c < 3; ++c) out(i, j, c) = u[c];
    }
  return out;
}

// The robust spread of zero-centred values from their sizes: 1.4826 x their median (a normal
// distribution's sigma); 0 for none.
double RobustSpread(std::vector<double> sizes) {
  if (sizes.empty()) return 0;
  const auto middle = sizes.begin() + std::ptrdiff_t(sizes.size() / 2);
  std::nth_element(sizes.begin(), middle, sizes.end());
  return 1.4826 * *middle;
}

// The robust spread of the differences between neighbouring heights, in mm.
double NeighbourSpreadMm(const Heightfield& hf) {
  const int w = hf.width(), h = hf.height_texels();
  std::vector<double> steps;
  steps.reserve(size_t(w) * size_t(h));
  for (int j = 0; j + 1 < h; ++j)
    for (int i = 0; i + 1 < w; ++i) {
      if (!hf.valid(i, j)) continue;
      if (hf.valid(i + 1, j)) steps.push_back(std::abs(hf.height(i + 1, j) - hf.height(i, j)));
      if (hf.valid(i, j + 1)) steps.push_back(std::abs(hf.height(i, j + 1) - hf.height(i, j)));
    }
  return RobustSpread(std::move(steps));
}

// The texels within `margin` of a step taller than `step_mm` between neighbours in the
// structured light's heights: a cliff's foot and brink, where a photometric normal is the mean
// over a footprint that holds the cliff's wall.
Image<uint8_t> NearSteps(const Heightfield& hf, double step_mm, int margin) {
  const int w = hf.width(), h = hf.height_texels();
  cv::Mat steps(h, w, CV_8U, cv::Scalar(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (!hf.valid(i, j)) continue;
      const bool right = i + 1 < w && hf.valid(i + 1, j) &&
                         std::abs(hf.height(i + 1, j) - hf.height(i, j)) > step_mm;
      const bool up = j + 1 < h && hf.valid(i, j + 1) &&
                      std::abs(hf.height(i, j + 1) - hf.height(i, j)) > step_mm;
      if (right) steps.at<uint8_t>(j, i) = steps.at<uint8_t>(j, i + 1) = 255;
      if (up) steps.at<uint8_t>(j, i) = steps.at<uint8_t>(j + 1, i) = 255;
    }
  if (margin > 0)
    cv::dilate(steps, steps,
               cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
  Image<uint8_t> out(w, h, 1, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) out(i, j) = steps.at<uint8_t>(j, i);
  return out;
}

// Step 1: each measured normal turned by the rotation from its smoothed field to the heights'
// smoothed normals. Those further from the heights' own normal than the limit are dropped
// first (NaN), so that they pull neither the smoothing nor the heights.
Image<float> CorrectNormals(const Heightfield& hf, const Image<float>& measured,
                            const FusionOptions& options, FusionReport& report) {
  const int w = hf.width(), h = hf.height_texels();
  const float min_cos = float(std::cos(options.max_disagreement_deg * std::numbers::pi / 180));
  Image<float> positions(w, h, 3, kNaN), kept(w, h, 3, kNaN);
  const double step_mm =
      options.step_mm > 0
          ? std::max(options.step_mm, options.step_noise_factor * NeighbourSpreadMm(hf))
          : 0.0;
  report.step_um = 1000 * step_mm;
  const Image<uint8_t> near_steps = step_mm > 0 ? NearSteps(hf, step_mm, options.step_margin_texels)
                                                : Image<uint8_t>(w, h, 1, uint8_t(0));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (!hf.valid(i, j)) continue;
      for (int c = 0; c < 3; ++c) positions(i, j, c) = hf.normal(i, j, c);
      if (!HasNormal(measured, i, j)) continue;
      if (near_steps(i, j)) {
        ++report.near_steps;
        continue;
      }
      if (NormalAt(measured, i, j).normalized().dot(NormalAt(positions, i, j)) < min_cos) {
        ++report.disagreeing;
        continue;
      }
      for (int c = 0; c < 3; ++c) kept(i, j, c) = measured(i, j, c);
    }
  // Both fields smoothed over the same texels, so that a cliff left out of one is out of both.
  Image<float> paired(w, h, 3, kNaN);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (HasNormal(kept, i, j))
        for (int c = 0; c < 3; ++c) paired(i, j, c) = positions(i, j, c);
  const Image<float> smooth_positions = SmoothNormals(paired, options.smoothing_texels);
  const Image<float> smooth_measured = SmoothNormals(kept, options.smoothing_texels);
  Image<float> out(w, h, 3, kNaN);
  double squares = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (!HasNormal(kept, i, j) || !HasNormal(smooth_measured, i, j) ||
          !HasNormal(smooth_positions, i, j))
        continue;
      const Eigen::Quaternionf turn = Eigen::Quaternionf::FromTwoVectors(
          NormalAt(smooth_measured, i, j), NormalAt(smooth_positions, i, j));
      const Eigen::Vector3f n = (turn * NormalAt(kept, i, j)).normalized();
      if (n.z() <= 0) continue;
      squares += std::pow(2 * std::atan2(turn.vec().norm(), std::abs(turn.w())), 2);
      ++report.normals;
      for (int c = 0; c < 3; ++c) out(i, j, c) = n[c];
    }
  report.correction_rms_deg =
      report.normals ? std::sqrt(squares / double(report.normals)) * 180 / std::numbers::pi : 0;
  return out;
}

double AngleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::clamp(double(a.normalized().dot(b.normalized())), -1.0, 1.0)) * 180 /
         std::numbers::pi;
}

}  // namespace

Status FusionOptions::Validate() const {
  return Check()
      .InRange("position_weight", position_weight, 1e-6, 1e6)
      .InRange("smoothing_texels", smoothing_texels, 0.5, 100.0)
      .InRange("max_disagreement_deg", max_disagreement_deg, 0.0, 90.0)
      .AtLeast("disagreement_scale", disagreement_scale, 0.0)
      .AtLeast("step_mm", step_mm, 0.0)
      .AtLeast("step_noise_factor", step_noise_factor, 0.0)
      .InRange("step_margin_texels", step_margin_texels, 0, 20)
      .InOpenRange("tolerance", tolerance, 0.0, 1.0)
      .InRange("max_iterations", max_iterations, 1, 1000000)
      .Done();
}

Result<Fusion> FusePositionsAndNormals(const Heightfield& hf, const Image<float>& measured,
                                       const FusionOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  const auto t0 = std::chrono::steady_clock::now();
  const int w = hf.width(), h = hf.height_texels();
  if (measured.width() != w || measured.height() != h || measured.channels() != 3) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the measured normals are {} x {} x {}, the heightfield {} x {} texels",
                     measured.width(), measured.height(), measured.channels(), w, h);
  }
  Fusion out;
  FusionReport& report = out.report;
  const Image<float> normals = CorrectNormals(hf, measured, options, report);

  // One unknown per valid texel; the normal equations (A^T A) h = A^T b assembled directly.
  std::vector<int> unknown(size_t(w) * size_t(h), -1);  // per texel, row-major
  auto index = [&](int i, int j) -> int& { return unknown[size_t(j) * size_t(w) + size_t(i)]; };
  Eigen::VectorXd start;
  {
    std::vector<double> heights;
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)
        if (hf.valid(i, j)) {
          index(i, j) = int(heights.size());
          heights.push_back(hf.height(i, j));
        }
    start = Eigen::Map<Eigen::VectorXd>(heights.data(), Eigen::Index(heights.size()));
  }
  report.texels = size_t(start.size());
  if (start.size() == 0)
    return MakeError(ErrorCode::kInvalidArgument, "the heightfield has no valid texel");
  const double lambda = options.position_weight, s = hf.pitch_mm;
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(size_t(start.size()) * 5);
  Eigen::VectorXd rhs = lambda * start;
  for (Eigen::Index k = 0; k < start.size(); ++k) entries.emplace_back(int(k), int(k), lambda);
  // The pairs (a, b) of neighbours along u or v, each with the step its mean normal says
  // (n_z (h_b - h_a) + s n_t = 0) and how far the structured light's step is from it.
  struct Pair {
    int a, b;
    double nz, step, disagreement;
  };
  std::vector<Pair> pairs;
  auto add_pair = [&](int ia, int ja, int ib, int jb, int axis) {
    if (ib >= w || jb >= h) return;
    const int a = index(ia, ja), b = index(ib, jb);
    if (a < 0 || b < 0 || !HasNormal(normals, ia, ja) || !HasNormal(normals, ib, jb)) return;
    const Eigen::Vector3f n = (NormalAt(normals, ia, ja) + NormalAt(normals, ib, jb)).normalized();
    const double step = -s * n[axis] / n.z();
    pairs.push_back({a, b, n.z(), step, (start[b] - start[a]) - step});
  };
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      add_pair(i, j, i + 1, j, 0);
      add_pair(i, j, i, j + 1, 1);
    }
  // Where the two disagree far beyond the structured light's noise, the normals are the ones
  // wrong (a groove finer than the camera's blur, a cliff's foot): Cauchy's weight on the pair,
  // its scale the disagreements' own robust spread.
  std::vector<double> sizes(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) sizes[k] = std::abs(pairs[k].disagreement);
  const double scale = options.disagreement_scale * RobustSpread(std::move(sizes));
  report.step_scale_um = 1000 * scale;
  for (const Pair& p : pairs) {
    const double weight = scale > 0 ? 1 / (1 + std::pow(p.disagreement / scale, 2))
                                    : 1.0;  // nz (h_b - h_a) = nz step
    const double c = weight * p.nz * p.nz;
    entries.emplace_back(p.a, p.a, c);
    entries.emplace_back(p.b, p.b, c);
    entries.emplace_back(p.a, p.b, -c);
    entries.emplace_back(p.b, p.a, -c);
    rhs[p.a] -= c * p.step;
    rhs[p.b] += c * p.step;
  }
  Eigen::SparseMatrix<double> system(start.size(), start.size());
  system.setFromTriplets(entries.begin(), entries.end());
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  cg.setTolerance(options.tolerance);
  cg.setMaxIterations(options.max_iterations);
  cg.compute(system);
  const Eigen::VectorXd fused = cg.solveWithGuess(rhs, start);
  report.iterations = int(cg.iterations());
  if (!fused.allFinite())
    return MakeError(ErrorCode::kInternal, "the fusion's solve diverged ({} iterations)",
                     report.iterations);
  if (cg.info() != Eigen::Success) {
    Logger("processing.fusion")
        ->warn("conjugate gradients stopped at {} iterations with residual {:.2g}",
               report.iterations, cg.error());
  }

  Heightfield& f = out.heightfield;
  f.pitch_mm = hf.pitch_mm;
  f.origin_u_mm = hf.origin_u_mm;
  f.origin_v_mm = hf.origin_v_mm;
  f.canvas_from_camera = hf.canvas_from_camera;
  f.height = hf.height.Clone();
  f.valid = hf.valid.Clone();
  f.max_height_mm = -std::numeric_limits<float>::infinity();
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (index(i, j) < 0) continue;
      f.height(i, j) = float(fused[index(i, j)]);
      f.max_height_mm = std::max(f.max_height_mm, f.height(i, j));
    }
  f.normal = NormalsFromHeights(f.height.view(), f.pitch_mm);
  if (options.measured_normals)
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)
        if (index(i, j) >= 0 && HasNormal(normals, i, j))
          for (int c = 0; c < 3; ++c) f.normal(i, j, c) = normals(i, j, c);
  double dh = 0, dn = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      if (index(i, j) < 0) continue;
      dh += std::pow(1000.0 * (f.height(i, j) - hf.height(i, j)), 2);
      dn += std::pow(AngleDeg(NormalAt(f.normal, i, j), NormalAt(hf.normal, i, j)), 2);
    }
  report.height_change_rms_um = std::sqrt(dh / double(report.texels));
  report.normal_change_rms_deg = std::sqrt(dn / double(report.texels));
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  Logger("processing.fusion")
      ->info(
          "{} texels, {} with a photometric normal ({} disagreeing, left out; "
          "corrected by {:.2f} deg RMS); heights moved {:.1f} um RMS, normals {:.2f} deg; "
          "{} iterations, {:.2f} s",
          report.texels, report.normals, report.disagreeing, report.correction_rms_deg,
          report.height_change_rms_um, report.normal_change_rms_deg, report.iterations,
          report.seconds);
  return out;
}

Map3D MapOnHeightfield(const Map3D& map, const Heightfield& hf) {
  Map3D out{map.xyz.Clone(), map.confidence.Clone(), map.valid.Clone()};
  const auto& canvas_from_camera = hf.canvas_from_camera;
  const Eigen::Vector3d centre = canvas_from_camera.translation();  // the camera's centre
  // Bilinear height at canvas (u, v); NaN off the grid or where a corner is not valid (its
  // height is NaN).
  auto height_at = [&](double u, double v) {
    const double x = (u - hf.origin_u_mm) / hf.pitch_mm, y = (v - hf.origin_v_mm) / hf.pitch_mm;
    if (x < 0 || y < 0 || std::floor(x) + 1 >= hf.width() ||
        std::floor(y) + 1 >= hf.height_texels())
      return kNaN;
    return BilinearSample(hf.height, x, y, 0);
  };
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) {
      if (!map.valid(x, y)) continue;
      const Eigen::Vector3d p(map.xyz(x, y, 0), map.xyz(x, y, 1), map.xyz(x, y, 2));
      const Eigen::Vector3d direction =
          canvas_from_camera.rotation() * p.normalized();  // canvas frame
      if (std::abs(direction.z()) < 1e-3) continue;
      double t = ((canvas_from_camera * Point3<frame::Camera>(p)).xyz - centre).norm();
      bool moved = false;
      for (int iteration = 0; iteration < 8; ++iteration) {  // t where the ray's z is h(u, v)
        const Eigen::Vector3d q = centre + t * direction;
        const float h = height_at(q.x(), q.y());
        if (!std::isfinite(h)) break;
        t = (double(h) - centre.z()) / direction.z();
        moved = true;
      }
      if (!moved) continue;
      const Eigen::Vector3d fused = t * p.normalized();
      for (int c = 0; c < 3; ++c) out.xyz(x, y, c) = float(fused[c]);
    }
  return out;
}

}  // namespace toile::processing
