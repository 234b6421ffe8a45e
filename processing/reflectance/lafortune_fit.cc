#include "toile/processing/reflectance/lafortune_fit.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <vector>

namespace toile::processing {
namespace {

// The linear part for one colour, from the weighted Gram sums of (1, L) against y.
struct Gram {
  double s0 = 0, s1 = 0, s2 = 0;  // sum w, sum w L, sum w L^2
  double y0 = 0, y1 = 0, yy = 0;  // sum w y, sum w L y, sum w y^2
};

struct Linear {
  double a = 0, b = 0;  // rho_d, rho_s
  double cost = 0;      // sum w (y - a - b L)^2
};

double CostOf(const Gram& g, double a, double b) {
  return std::max(
      0.0, g.yy - 2 * a * g.y0 - 2 * b * g.y1 + a * a * g.s0 + 2 * a * b * g.s1 + b * b * g.s2);
}

// min sum w (y - a - b L)^2 with a >= 0, 0 <= b <= b_max: the unconstrained solution, else the
// best on the box's faces.
Linear SolveLinear(const Gram& g, double b_max) {
  Linear best;
  if (g.s0 <= 0) return best;
  const double det = g.s0 * g.s2 - g.s1 * g.s1;
  if (det > 1e-12 * g.s0 * std::max(g.s2, 1e-300)) {
    const double a = (g.s2 * g.y0 - g.s1 * g.y1) / det, b = (g.s0 * g.y1 - g.s1 * g.y0) / det;
    if (a >= 0 && b >= 0 && b <= b_max) return {a, b, CostOf(g, a, b)};
  }
  auto consider = [&](double a, double b) {
    const double c = CostOf(g, a, b);
    if (c < best.cost) best = {a, b, c};
  };
  const double a_only = std::max(0.0, g.y0 / g.s0);
  best = {a_only, 0, CostOf(g, a_only, 0)};
  if (g.s2 > 0) consider(0, std::clamp(g.y1 / g.s2, 0.0, b_max));
  if (std::isfinite(b_max) && b_max > 0)
    consider(std::max(0.0, (g.y0 - b_max * g.s1) / g.s0), b_max);
  return best;
}

// The linear part of the three colours for one lobe: each colour's own rho_s, or one grey rho_s
// shared by the three (a dielectric's highlight has the lamp's colour). Within [0, bounds[c]].
std::array<Linear, 3> SolveColours(const std::array<Gram, 3>& g,
                                   const std::array<double, 3>& bounds, bool grey) {
  std::array<Linear, 3> out;
  if (!grey) {
    for (int c = 0; c < 3; ++c) out[c] = SolveLinear(g[c], bounds[c]);
    return out;
  }
  // rho_d of each colour projected out: cost(b) = const - 2 b num + b^2 den, over the colours
  // whose rho_d is free; a colour whose rho_d would go negative has it at 0 (an active set).
  double b_max = INFINITY;
  for (int c = 0; c < 3; ++c)
    if (g[c].s0 > 0) b_max = std::min(b_max, bounds[c]);
  std::array<bool, 3> at_zero = {false, false, false};
  double b = 0;
  for (int pass = 0; pass < 3; ++pass) {
    double num = 0, den = 0;
    for (int c = 0; c < 3; ++c) {
      if (g[c].s0 <= 0) continue;
      num += at_zero[c] ? g[c].y1 : g[c].y1 - g[c].s1 * g[c].y0 / g[c].s0;
      den += at_zero[c] ? g[c].s2 : g[c].s2 - g[c].s1 * g[c].s1 / g[c].s0;
    }
    b = den > 0 ? std::clamp(num / den, 0.0, b_max) : 0.0;
    bool changed = false;
    for (int c = 0; c < 3; ++c)
      if (g[c].s0 > 0 && !at_zero[c] && g[c].y0 - b * g[c].s1 < 0) changed = at_zero[c] = true;
    if (!changed) break;
  }
  for (int c = 0; c < 3; ++c) {
    const double a =
        g[c].s0 <= 0 || at_zero[c] ? 0.0 : std::max(0.0, (g[c].y0 - b * g[c].s1) / g[c].s0);
    out[c] = {a, b,
              g[c].s0 > 0 ? CostOf(g[c], a, b) : 0.0};  // grey in every colour, measured or not
  }
  return out;
}

struct Lobe {
  double cx = -1, cy = -1, s = 0;  // k = exp(s)
  double k() const { return std::exp(s); }
};

// Per-texel scratch, reused by the thread.
struct Work {
  Lobe evaluated{NAN, NAN, NAN};  // what `lobe` and `log_dot` hold
  std::vector<double> lobe, d_cx, d_cy, d_s, dot, log_dot;
  std::vector<float> weight[3];  // validity times the robust weight
  std::vector<double> y[3];      // each colour's values, 0 where not measured
  std::array<Gram, 3> diffuse;   // the sums without the lobe (s0, y0, yy) at these weights
  double peak_bound[3] = {INFINITY, INFINITY, INFINITY};  // max_peak_ratio x brightest sample
};

// The largest rho_s the lobe may take in each colour: its peak within the bound. The peak is over
// every lamp and view direction, max(|Cx|, |Cy|, 1)^k (the largest value of C . (u * v) for unit
// u and v), not only the capture's views: a renderer shows views the capture never had, and a
// lobe with |Cx| > 1 held at the capture's view peaks orders of magnitude higher towards grazing
// (a sparkle).
std::array<double, 3> RhoSBounds(const Lobe& lobe, const Work& w) {
  std::array<double, 3> bound = {INFINITY, INFINITY, INFINITY};
  if (!std::isfinite(w.peak_bound[0])) return bound;  // no bound, or no views to bound it over
  const double log_peak =
      lobe.k() * std::log(std::max({std::abs(lobe.cx), std::abs(lobe.cy), 1.0}));
  for (int c = 0; c < 3; ++c) bound[c] = std::exp(std::log(w.peak_bound[c]) - log_peak);
  return bound;
}

// The lobe at every sample (its logarithm kept for the derivatives).
void EvaluateLobe(const TexelSamples& t, const Lobe& lobe, Work& w) {
  if (w.evaluated.cx == lobe.cx && w.evaluated.cy == lobe.cy && w.evaluated.s == lobe.s) return;
  const double k = lobe.k(), cx = lobe.cx, cy = lobe.cy;
  for (int i = 0; i < t.count; ++i) {
    const double dot = cx * t.px[i] + cy * t.py[i] + t.pz[i];
    w.dot[i] = dot;
    if (!(dot > 0)) {
      w.lobe[i] = 0;
      continue;
    }
    w.log_dot[i] = std::log(dot);
    w.lobe[i] = std::exp(k * w.log_dot[i]);
  }
  w.evaluated = lobe;
}

// Its derivatives in (Cx, Cy, s = log k), from the values EvaluateLobe left for `lobe`.
void LobeDerivatives(const TexelSamples& t, const Lobe& lobe, Work& w) {
  EvaluateLobe(t, lobe, w);
  const double k = lobe.k();
  for (int i = 0; i < t.count; ++i) {
    const double value = w.lobe[i];
    if (value == 0) {
      w.d_cx[i] = w.d_cy[i] = w.d_s[i] = 0;
      continue;
    }
    const double g = k * value / w.dot[i];
    w.d_cx[i] = g * t.px[i];
    w.d_cy[i] = g * t.py[i];
    w.d_s[i] = k * value * w.log_dot[i];
  }
}

// The sums that do not depend on the lobe, once the weights are set.
void SumWithoutTheLobe(Work& w) {
  for (int c = 0; c < 3; ++c) {
    Gram& g = w.diffuse[c];
    g = {};
    for (size_t i = 0; i < w.y[c].size(); ++i) {
      const double wi = w.weight[c][i], y = w.y[c][i];
      g.s0 += wi;
      g.y0 += wi * y;
      g.yy += wi * y * y;
    }
  }
}

// The Gram sums of the three colours: those with the lobe added to those without it.
std::array<Gram, 3> GramsOf(const Work& w) {
  std::array<Gram, 3> g = w.diffuse;
  for (int c = 0; c < 3; ++c) {
    const float* weight = w.weight[c].data();
    const double* y = w.y[c].data();
    double s1 = 0, s2 = 0, y1 = 0;
    for (size_t i = 0; i < w.lobe.size(); ++i) {
      if (weight[i] == 0) continue;  // unmeasured: its lobe may be anything, even infinite
      const double l = w.lobe[i], wl = weight[i] * l;
      s1 += wl;
      s2 += wl * l;
      y1 += wl * y[i];
    }
    g[c].s1 = s1;
    g[c].s2 = s2;
    g[c].y1 = y1;
  }
  return g;
}

struct Evaluation {
  std::array<Gram, 3> grams;  // at the lobe evaluated
  std::array<Linear, 3> linear;
  double cost = 0;  // weighted squares plus the prior
};

Evaluation Evaluate(const TexelSamples& t, const Lobe& lobe, double prior_weight, bool grey,
                    Work& w) {
  EvaluateLobe(t, lobe, w);
  Evaluation e;
  e.grams = GramsOf(w);
  e.linear = SolveColours(e.grams, RhoSBounds(lobe, w), grey);
  for (const Linear& lin : e.linear) e.cost += lin.cost;
  e.cost += prior_weight * ((lobe.cx + 1) * (lobe.cx + 1) + (lobe.cy + 1) * (lobe.cy + 1));
  return e;
}

void Clamp(Lobe& lobe, const LafortuneFitOptions& o) {
  lobe.cx = std::clamp(lobe.cx, -o.max_lobe_xy, o.max_lobe_xy);
  lobe.cy = std::clamp(lobe.cy, -o.max_lobe_xy, o.max_lobe_xy);
  lobe.s = std::clamp(lobe.s, std::log(o.min_k), std::log(o.max_k));
}

// Levenberg-Marquardt on the lobe, the linear part projected out. Returns the steps taken.
int Minimise(const TexelSamples& t, Lobe& lobe, double prior_weight, const LafortuneFitOptions& o,
             Work& w, Evaluation& current) {
  double mu = 1e-3;
  int steps = 0;
  for (int iteration = 0; iteration < o.max_iterations; ++iteration) {
    LobeDerivatives(t, lobe, w);
    Eigen::Matrix3d jtj = Eigen::Matrix3d::Zero();
    Eigen::Vector3d jtr = Eigen::Vector3d::Zero();
    // sum_c b_c^2 sum_i w_ci d d^T, in one pass over the samples: the colours' weights, each
    // times its b^2, summed first.
    double b2_weight[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c)
      if (current.linear[c].b > 0) b2_weight[c] = current.linear[c].b * current.linear[c].b;
    for (int i = 0; i < t.count; ++i) {
      const double wi = b2_weight[0] * w.weight[0][i] + b2_weight[1] * w.weight[1][i] +
                        b2_weight[2] * w.weight[2][i];
      if (wi == 0) continue;
      const Eigen::Vector3d d(w.d_cx[i], w.d_cy[i], w.d_s[i]);
      jtj.noalias() += wi * d * d.transpose();
    }
    for (int c = 0; c < 3; ++c) {
      const Linear& lin = current.linear[c];
      if (lin.b <= 0) continue;  // no lobe in this colour: its residuals do not move with it
      const float* weight = w.weight[c].data();
      const double* y = w.y[c].data();
      const double s0 = current.grams[c].s0, s1 = current.grams[c].s1, s2 = current.grams[c].s2;
      Eigen::Vector3d a1 = Eigen::Vector3d::Zero(), al = Eigen::Vector3d::Zero(),
                      gr = Eigen::Vector3d::Zero();
      for (size_t i = 0; i < w.lobe.size(); ++i) {
        if (weight[i] == 0) continue;
        const double wi = weight[i], l = w.lobe[i];
        const Eigen::Vector3d d(w.d_cx[i], w.d_cy[i], w.d_s[i]);
        const double r = y[i] - lin.a - lin.b * l;
        a1 += wi * d;
        al += wi * l * d;
        gr += wi * r * d;
      }
      // g_j = b dL_j; J_j = -(I - P) g_j with P onto the active columns of (1, L).
      const double b2 = lin.b * lin.b;
      Eigen::Matrix3d projected = Eigen::Matrix3d::Zero();
      if (lin.a > 0) {
        const double det = s0 * s2 - s1 * s1;
        if (det > 1e-12 * s0 * s2) {
          Eigen::Matrix<double, 2, 3> at;
          at.row(0) = a1.transpose();
          at.row(1) = al.transpose();
          Eigen::Matrix2d inv;
          inv << s2, -s1, -s1, s0;
          inv /= det;
          projected = at.transpose() * inv * at;
        }
      } else if (s2 > 0) {
        projected = al * al.transpose() / s2;
      }
      jtj -= b2 * projected;
      jtr -= lin.b * gr;
    }
    jtj(0, 0) += prior_weight;
    jtj(1, 1) += prior_weight;
    jtr(0) += prior_weight * (lobe.cx + 1);
    jtr(1) += prior_weight * (lobe.cy + 1);
    if (jtr.norm() < 1e-14 * (1 + current.cost)) break;
    bool accepted = false;
    for (int attempt = 0; attempt < 8 && !accepted; ++attempt) {
      Eigen::Matrix3d damped = jtj;
      for (int j = 0; j < 3; ++j) damped(j, j) += mu * std::max(jtj(j, j), 1e-12);
      const Eigen::Vector3d delta = damped.ldlt().solve(-jtr);
      Lobe trial{lobe.cx + delta(0), lobe.cy + delta(1), lobe.s + delta(2)};
      Clamp(trial, o);
      Evaluation next = Evaluate(t, trial, prior_weight, o.grey_specular, w);
      if (next.cost < current.cost) {
        const double gain = current.cost - next.cost;
        lobe = trial;
        current = next;
        mu = std::max(mu / 3, 1e-9);
        accepted = true;
        ++steps;
        if (gain < 1e-9 * current.cost) return steps;
      } else {
        mu *= 4;
      }
    }
    if (!accepted) break;
  }
  return steps;
}

double Huber(double r, double scale) {
  const double a = std::abs(r);
  return a <= scale ? r * r : 2 * scale * a - scale * scale;
}

thread_local Work work;

double IntegerPower(double x, unsigned n) {
  double result = 1;
  for (; n; n >>= 1, x *= x)
    if (n & 1) result *= x;
  return result;
}

void Prepare(const TexelSamples& t, const LafortuneFitOptions& o, Work& w) {
  w.evaluated = Lobe{NAN, NAN, NAN};  // the last texel's
  w.lobe.resize(size_t(t.count));
  w.d_cx.resize(size_t(t.count));
  w.d_cy.resize(size_t(t.count));
  w.d_s.resize(size_t(t.count));
  w.dot.resize(size_t(t.count));
  w.log_dot.resize(size_t(t.count));
  for (int c = 0; c < 3; ++c) {
    w.weight[c].resize(size_t(t.count));
    w.y[c].resize(size_t(t.count));
    double brightest = 0;
    for (int i = 0; i < t.count; ++i) {
      const bool measured = std::isfinite(t.value[c][i]);
      w.weight[c][i] = measured ? 1.f : 0.f;
      w.y[c][i] = measured ? t.value[c][i] : 0;
      if (measured) brightest = std::max(brightest, double(t.value[c][i]));
    }
    w.peak_bound[c] = o.max_peak_ratio > 0 && int(t.vx.size()) == t.count
                          ? o.max_peak_ratio * std::max(brightest, 1e-6)
                          : INFINITY;
  }
  SumWithoutTheLobe(w);
}

// The start: the best of a few mirror lobes (Cx = Cy = -1) of increasing sharpness, and the
// prior's weight from its specular signal.
Lobe Start(const TexelSamples& t, const LafortuneFitOptions& o, Work& w, double& prior_weight) {
  Lobe best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int i = 0; i < t.count; ++i) {
    const double dot = double(t.pz[i]) - t.px[i] - t.py[i];
    w.dot[i] = dot;
    w.log_dot[i] = dot > 0 ? std::log(dot) : -std::numeric_limits<double>::infinity();
  }
  for (double k : {2.0, 6.0, 16.0, 40.0, 100.0, 250.0}) {
    const double kk = std::clamp(k, o.min_k, o.max_k);
    Lobe lobe{-1, -1, std::log(kk)};
    if (kk == std::floor(kk)) {  // by multiplication, far cheaper than an exponential
      for (int i = 0; i < t.count; ++i)
        w.lobe[i] = std::isfinite(w.log_dot[i]) ? IntegerPower(w.dot[i], unsigned(kk)) : 0;
    } else {
      for (int i = 0; i < t.count; ++i) w.lobe[i] = std::exp(kk * w.log_dot[i]);
    }
    w.evaluated = lobe;
    double cost = 0;
    for (const Linear& lin : SolveColours(GramsOf(w), RhoSBounds(lobe, w), o.grey_specular))
      cost += lin.cost;
    if (cost < best_cost) {
      best_cost = cost;
      best = lobe;
    }
  }
  const Evaluation e = Evaluate(t, best, 0, o.grey_specular, w);
  double specular = 0;
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < t.count; ++i)
      if (w.weight[c][i] > 0) specular += std::pow(e.linear[c].b * w.lobe[i], 2);
  prior_weight = o.lobe_prior * o.lobe_prior * specular;
  return best;
}

// Both fits start here: the validity weights, too few samples (nullopt), the start and the
// prior's weight.
std::optional<Lobe> Begin(const TexelSamples& t, const LafortuneFitOptions& o, Work& w,
                          LafortuneFit& fit) {
  Prepare(t, o, w);
  for (const std::vector<float>& weights : w.weight) {
    int n = 0;
    for (int i = 0; i < t.count; ++i) n += weights[i] > 0;
    if (n < o.min_samples) return std::nullopt;
  }
  return Start(t, o, w, fit.prior_weight);
}

LafortuneMaterial MaterialOf(const Lobe& lobe, const Evaluation& e) {
  LafortuneMaterial m;
  for (int c = 0; c < 3; ++c) {
    m.rho_d[c] = e.linear[c].a;
    m.rho_s[c] = e.linear[c].b;
  }
  m.lobe = {lobe.cx, lobe.cy, 1, lobe.k()};
  return m;
}

// The rho_d of colour c's weighted sums without a lobe.
double DiffuseRhoD(const Gram& g) { return g.s0 > 0 ? std::max(0.0, g.y0 / g.s0) : 0; }

// Whether the lobe explains more than noise would: the data's cost without it (rho_d alone, the
// last robust weights) against with it, by the Bayesian information criterion. A lobe
// fitted to a sample's noise in a gap between lamp positions (a sharp k, a huge rho_s) renders a
// highlight no lamp ever showed; so does one whose values overflowed.
bool KeepsItsLobe(const TexelSamples& t, const LafortuneFitOptions& o, const Work& w,
                  const Evaluation& e) {
  for (const Linear& lin : e.linear)
    if (!std::isfinite(lin.a) || !std::isfinite(lin.b) || !std::isfinite(lin.cost)) return false;
  if (o.lobe_evidence <= 0) return true;
  double with = 0, without = 0;
  int n = 0;
  for (int c = 0; c < 3; ++c) {
    with += e.linear[c].cost;
    const Gram& g = w.diffuse[c];
    without += CostOf(g, DiffuseRhoD(g), 0);
    for (int i = 0; i < t.count; ++i) n += w.weight[c][i] > 0;
  }
  // rho_d (RGB), rho_s (RGB or grey), Cx, Cy, k
  const int lobe_parameters = o.grey_specular ? 4 : 6, parameters = 3 + lobe_parameters;
  if (n <= parameters) return without > with;
  const double variance = with / double(n - parameters);
  return without - with > o.lobe_evidence * lobe_parameters * std::log(double(n)) * variance;
}

// The texel as diffuse: rho_d from the last robust weights, no lobe.
LafortuneMaterial DiffuseOnly(const LafortuneFitOptions& o, const Work& w) {
  LafortuneMaterial m;
  for (int c = 0; c < 3; ++c) {
    m.rho_d[c] = DiffuseRhoD(w.diffuse[c]);
    m.rho_s[c] = 0;
  }
  m.lobe = {-1, -1, 1, o.min_k};
  return m;
}

}  // namespace

Status LafortuneFitOptions::Validate() const {
  return Check()
      .InRange("max_iterations", max_iterations, 1, 1000)
      .InRange("robust_rounds", robust_rounds, 1, 20)
      .Positive("loss_scale", loss_scale)
      .AtLeast("min_k", min_k, 1.0)
      .That(max_k > min_k && max_k <= 10000, "max_k", "must be above min_k and at most 10000")
      .InRange("max_lobe_xy", max_lobe_xy, 1.0, 3.0)
      .NonNegative("lobe_prior", lobe_prior)
      .AtLeast("min_samples", min_samples, 4)
      .NonNegative("lobe_evidence", lobe_evidence)
      .NonNegative("max_peak_ratio", max_peak_ratio)
      .Done();  // grey_specular: either way
}

namespace {

// ScoreLafortune with the lobe's value at sample i from `lobe_at(i)`.
template <typename LobeAt>
void Score(const TexelSamples& t, const LafortuneFitOptions& o, LobeAt lobe_at, LafortuneFit& fit) {
  const auto& m = fit.material;
  double huber = 0, squares = 0;
  int n = 0;
  for (int i = 0; i < t.count; ++i) {
    const double lobe = lobe_at(i);
    for (int c = 0; c < 3; ++c) {
      if (!std::isfinite(t.value[c][i])) continue;
      const double r = t.value[c][i] - m.rho_d[c] - m.rho_s[c] * lobe;
      huber += Huber(r, o.loss_scale);
      squares += r * r;
      ++n;
    }
  }
  fit.cost = huber + fit.prior_weight * (std::pow(m.lobe.cx + 1, 2) + std::pow(m.lobe.cy + 1, 2));
  fit.rms = n ? std::sqrt(squares / n) : 0;
  fit.samples = n;
}

}  // namespace

void ScoreLafortune(const TexelSamples& t, const LafortuneFitOptions& o, LafortuneFit& fit) {
  const LafortuneLobe& lobe = fit.material.lobe;
  Score(
      t, o,
      [&](int i) {
        // The lobe of the products (vx lx, vy ly, vz lz): v = (1, 1, 1), l = the products.
        const double ones[3] = {1, 1, 1}, products[3] = {t.px[i], t.py[i], t.pz[i]};
        return LafortuneLobeTerm(lobe.cx, lobe.cy, lobe.cz, lobe.k, ones, products);
      },
      fit);
}

LafortuneFit FitLafortune(const TexelSamples& t, const LafortuneFitOptions& o) {
  LafortuneFit fit;
  Work& w = work;
  auto start = Begin(t, o, w, fit);
  if (!start) return fit;
  Lobe lobe = *start;
  Evaluation e = Evaluate(t, lobe, fit.prior_weight, o.grey_specular, w);
  for (int round = 0; round < o.robust_rounds; ++round) {
    if (round > 0) {
      // Huber's weights from the residuals of the last round.
      EvaluateLobe(t, lobe, w);
      bool changed = false;
      for (int c = 0; c < 3; ++c)
        for (int i = 0; i < t.count; ++i) {
          if (!std::isfinite(t.value[c][i])) continue;
          const double r = std::abs(t.value[c][i] - e.linear[c].a - e.linear[c].b * w.lobe[i]);
          const float weight = r <= o.loss_scale ? 1.f : float(o.loss_scale / r);
          changed |= std::abs(weight - w.weight[c][i]) > 1e-3f;
          w.weight[c][i] = weight;
        }
      if (!changed) break;
      SumWithoutTheLobe(w);
      e = Evaluate(t, lobe, fit.prior_weight, o.grey_specular, w);
    }
    fit.iterations += Minimise(t, lobe, fit.prior_weight, o, w, e);
  }
  fit.material = MaterialOf(lobe, e);
  fit.fitted = true;
  if (!KeepsItsLobe(t, o, w, e)) {
    fit.material = DiffuseOnly(o, w);
    Score(
        t, o, [](int) { return 0.0; }, fit);  // rho_s is 0
  } else {
    EvaluateLobe(t, lobe, w);  // as ScoreLafortune would, by exp(k log) for pow
    Score(
        t, o, [&](int i) { return w.lobe[i]; }, fit);
  }
  return fit;
}

namespace {

struct SampleResidual {
  double px, py, pz, y;
  template <typename T>
  bool operator()(const T* rho_d, const T* rho_s, const T* lobe, T* residual) const {
    const T v[3] = {T(1), T(1), T(1)}, l[3] = {T(px), T(py), T(pz)};
    residual[0] =
        T(y) - rho_d[0] - rho_s[0] * LafortuneLobeTerm(lobe[0], lobe[1], T(1), lobe[2], v, l);
    return true;
  }
};

struct PriorResidual {
  double weight;
  template <typename T>
  bool operator()(const T* lobe, T* residual) const {
    residual[0] = T(weight) * (lobe[0] + T(1));
    residual[1] = T(weight) * (lobe[1] + T(1));
    return true;
  }
};

}  // namespace

LafortuneFit FitLafortuneCeres(const TexelSamples& t, const LafortuneFitOptions& o) {
  LafortuneFit fit;
  Work& w = work;
  const auto begun = Begin(t, o, w, fit);
  if (!begun) return fit;
  const Lobe start = *begun;
  const Evaluation e = Evaluate(t, start, fit.prior_weight, o.grey_specular, w);
  double rho_d[3], rho_s[3], lobe[3] = {start.cx, start.cy, start.k()};
  ceres::Problem problem;
  for (int c = 0; c < 3; ++c) {
    rho_d[c] = e.linear[c].a;
    rho_s[c] = e.linear[c].b;
    for (int i = 0; i < t.count; ++i) {
      if (!std::isfinite(t.value[c][i])) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SampleResidual, 1, 1, 1, 3>(
                                   new SampleResidual{t.px[i], t.py[i], t.pz[i], t.value[c][i]}),
                               new ceres::HuberLoss(o.loss_scale), &rho_d[c],
                               &rho_s[o.grey_specular ? 0 : c], lobe);
    }
    if (problem.HasParameterBlock(&rho_d[c])) problem.SetParameterLowerBound(&rho_d[c], 0, 0);
    if (problem.HasParameterBlock(&rho_s[c])) problem.SetParameterLowerBound(&rho_s[c], 0, 0);
  }
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorResidual, 2, 3>(
                               new PriorResidual{std::sqrt(fit.prior_weight)}),
                           nullptr, lobe);
  for (int j = 0; j < 2; ++j) {
    problem.SetParameterLowerBound(lobe, j, -o.max_lobe_xy);
    problem.SetParameterUpperBound(lobe, j, o.max_lobe_xy);
  }
  problem.SetParameterLowerBound(lobe, 2, o.min_k);
  problem.SetParameterUpperBound(lobe, 2, o.max_k);
  ceres::Solver::Options options;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  for (int c = 0; c < 3; ++c) {
    fit.material.rho_d[c] = rho_d[c];
    fit.material.rho_s[c] = rho_s[o.grey_specular ? 0 : c];
  }
  fit.material.lobe = {lobe[0], lobe[1], 1, lobe[2]};
  fit.iterations = int(summary.iterations.size());
  fit.fitted = true;
  ScoreLafortune(t, o, fit);
  return fit;
}

}  // namespace toile::processing
