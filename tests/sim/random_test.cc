// The simulator's noise: its normals and Poisson counts have the distributions they claim, so
// that a simulated sensor's noise is a real sensor's (docs/simulator.md).
#include "toile/sim/random.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace toile::sim {
namespace {

double NormalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Kolmogorov-Smirnov distance of `values` from the standard normal.
double KsDistance(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const double n = double(values.size());
  double d = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    const double f = NormalCdf(values[i]);
    d = std::max({d, std::abs(f - double(i) / n), std::abs(f - double(i + 1) / n)});
  }
  return d;
}

TEST(Random, GaussianIsAStandardNormalInItsBodyAndTails) {
  for (uint64_t key : {1, 2, 3}) {
    CounterRng rng(key, 7);
    const int n = 1'000'000;
    std::vector<double> values(n);
    double sum = 0, sum2 = 0, beyond3 = 0, beyond4 = 0;
    for (double& v : values) {
      v = rng.Gaussian();
      sum += v;
      sum2 += v * v;
      beyond3 += std::abs(v) > 3;
      beyond4 += std::abs(v) > 4;
    }
    EXPECT_LT(std::abs(sum / n), 4 / std::sqrt(n)) << key;
    EXPECT_NEAR(sum2 / n, 1, 4 * std::sqrt(2.0 / n)) << key;
    // 2 P(z > 3) = 0.0026998, 2 P(z > 4) = 6.334e-5: the ziggurat's base and its tail.
    EXPECT_NEAR(beyond3 / n, 0.0026998, 4 * std::sqrt(0.0027 / n)) << key;
    EXPECT_NEAR(beyond4 / n, 6.334e-5, 4 * std::sqrt(6.3e-5 / n)) << key;
    EXPECT_LT(KsDistance(std::move(values)) * std::sqrt(n), 1.63) << key;  // 99 % level
  }
}

// Each side of the two switches (10: multiplied uniforms to transformed rejection; 64: exact to
// the normal approximation).
TEST(Random, PoissonCountsFollowThePoissonLaw) {
  CounterRng rng(5, 11);
  for (double mean : {0.3, 3.0, 9.9, 10.0, 13.0, 30.0, 63.9}) {
    const int n = 200'000;
    std::vector<int> histogram(256);
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
      const double k = rng.Poisson(mean);
      ASSERT_EQ(k, std::floor(k));
      ASSERT_GE(k, 0);
      sum += k;
      sum2 += k * k;
      ++histogram[std::min<size_t>(255, size_t(k))];
    }
    const double m = sum / n, var = sum2 / n - m * m;
    EXPECT_NEAR(m, mean, 4 * std::sqrt(mean / n)) << mean;
    EXPECT_NEAR(var, mean, 4 * mean * std::sqrt(2.0 / n) + 4 * std::sqrt(mean / n)) << mean;
    // Pearson's chi-square over the bins expecting 20 or more counts: under its 99.9 % point.
    double chi2 = 0, log_p = -mean;
    int bins = 0;
    for (int k = 0; k < 255; ++k, log_p += std::log(mean) - std::log(k)) {
      const double expected = n * std::exp(log_p);
      if (expected < 20) continue;
      chi2 += (histogram[size_t(k)] - expected) * (histogram[size_t(k)] - expected) / expected;
      ++bins;
    }
    const double dof = bins - 1;
    EXPECT_LT(chi2, dof + 3.1 * std::sqrt(2 * dof) + 3) << mean << " over " << bins << " bins";
  }
}

TEST(Random, AStreamDependsOnlyOnItsKeyAndIndex) {
  CounterRng a(9, 4), b(9, 4), c(9, 5);
  for (int i = 0; i < 1000; ++i) {
    const double x = a.Gaussian(), y = b.Gaussian();
    EXPECT_EQ(x, y);
    EXPECT_NE(x, c.Gaussian());
    EXPECT_EQ(a.Poisson(20), b.Poisson(20));
  }
}

}  // namespace
}  // namespace toile::sim
