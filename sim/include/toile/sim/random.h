// Counter-based random numbers: the value for (key, index) does not depend on the order in
// which threads ask for it, so that renders are identical byte for byte for the same seed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

namespace toile::sim {

constexpr uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

constexpr uint64_t HashKey(uint64_t a, uint64_t b) {
  return Mix64(a ^ Mix64(b + 0x632be59bd9b4e019ull));
}

// A small stream of numbers for one (key, index).
class CounterRng {
 public:
  CounterRng(uint64_t key, uint64_t index) : state_(HashKey(key, index)) {}
  uint64_t Next() { return Mix64(state_ += 0x9e3779b97f4a7c15ull); }
  // In [0, 1).
  double Uniform() { return double(Next() >> 11) * 0x1.0p-53; }
  // Standard normal by Marsaglia and Tsang's ziggurat (2000): one 64-bit number picks a layer,
  // a sign and a point; 99 % of the points fall inside a layer's rectangle and are returned.
  double Gaussian() {
    const ZigguratLayers& z = ZigguratLayers::Get();
    for (;;) {
      const uint64_t bits = Next();
      const int layer = int(bits & (ZigguratLayers::kLayers - 1));
      const double sign = (bits & ZigguratLayers::kLayers) ? -1.0 : 1.0;
      const double x = double(bits >> 11) * 0x1.0p-53 * z.width[layer];
      if (x < z.width[layer + 1]) return sign * x;
      if (layer == 0) return sign * NormalTail(z.width[1]);
      // The wedge between the layer's rectangle and the curve.
      const double y = z.f[layer] + Uniform() * (z.f[layer + 1] - z.f[layer]);
      if (y < std::exp(-0.5 * x * x)) return sign * x;
    }
  }
  // Poisson-distributed count of mean `mean`, exact below 64: multiplied uniforms (Knuth) under
  // 10, Hörmann's transformed rejection (PTRS, 1993: about 1.2 pairs of uniforms a count) from 10;
  // the normal approximation above 64, where it is accurate to well under the read noise.
  double Poisson(double mean) {
    if (mean <= 0) return 0;
    if (mean > 64) return std::max(0.0, std::round(mean + std::sqrt(mean) * Gaussian()));
    if (mean >= 10) return TransformedRejectionPoisson(mean);
    const double limit = std::exp(-mean);
    double product = Uniform();
    int count = 0;
    while (product > limit) {
      ++count;
      product *= Uniform();
    }
    return count;
  }

 private:
  // The ziggurat's layers under exp(-x^2 / 2), x >= 0, each of the same area: layer i spans
  // [0, width[i]] between the heights f[i] and f[i + 1]. Layer 0 is the base strip and the tail
  // beyond r = width[1], its width[0] the base's area over f(r); width[kLayers] is 0.
  struct ZigguratLayers {
    static constexpr int kLayers = 128;
    static constexpr double kR = 3.442619855899;          // Marsaglia and Tsang's r and
    static constexpr double kArea = 9.91256303526217e-3;  // layer area for 128 layers
    double width[kLayers + 1];
    double f[kLayers + 1];

    static const ZigguratLayers& Get() {
      static const ZigguratLayers layers;
      return layers;
    }
    ZigguratLayers() {
      f[1] = std::exp(-0.5 * kR * kR);
      width[0] = kArea / f[1];
      f[0] = 0;
      width[1] = kR;
      for (int i = 1; i < kLayers - 1; ++i) {
        f[i + 1] = f[i] + kArea / width[i];
        width[i + 1] = std::sqrt(-2 * std::log(f[i + 1]));
      }
      f[kLayers] = 1;
      width[kLayers] = 0;
    }
  };
  // A normal beyond r (Marsaglia, 1964).
  double NormalTail(double r) {
    for (;;) {
      const double x = -std::log(1.0 - Uniform()) / r;
      const double y = -std::log(1.0 - Uniform());
      if (2 * y > x * x) return r + x;
    }
  }
  // PTRS for mean >= 10: a transformed uniform proposes k, a squeeze accepts most proposals
  // without the exact test against the Poisson probability.
  double TransformedRejectionPoisson(double mean) {
    const double root = std::sqrt(mean), log_mean = std::log(mean);
    const double b = 0.931 + 2.53 * root;
    const double a = -0.059 + 0.02483 * b;
    const double inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
    const double v_r = 0.9277 - 3.6224 / (b - 2);
    for (;;) {
      const double u = Uniform() - 0.5;
      const double v = Uniform();
      const double us = 0.5 - std::abs(u);
      const double k = std::floor((2 * a / us + b) * u + mean + 0.43);
      if (us >= 0.07 && v <= v_r) return k;
      if (k < 0 || (us < 0.013 && v > us)) continue;
      if (std::log(v * inv_alpha / (a / (us * us) + b)) <= -mean + k * log_mean - LogFactorial(k))
        return k;
    }
  }
  // log(k!): the product under 10, Stirling's series from there (its error under 1e-10).
  static double LogFactorial(double k) {
    if (k < 10) {
      double f = 1;
      for (int i = 2; i <= int(k); ++i) f *= i;
      return std::log(f);
    }
    const double n = k + 1, inv = 1 / n, inv2 = inv * inv;
    return (n - 0.5) * std::log(n) - n + 0.5 * std::log(2 * std::numbers::pi) +
           inv * (1.0 / 12 - inv2 * (1.0 / 360 - inv2 / 1260));
  }

  uint64_t state_;
};

}  // namespace toile::sim
