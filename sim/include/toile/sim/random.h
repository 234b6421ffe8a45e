// Counter-based random numbers: the value for (key, index) does not depend on the order in
// which threads ask for it, so that renders are identical byte for byte for the same seed.
#pragma once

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
  // Standard normal (Box-Muller; the second value of each pair is kept for the next call).
  double Gaussian() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * std::numbers::pi * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * std::numbers::pi * u2);
  }
  // Poisson-distributed count of mean `mean`: exact (Knuth) for small means, the normal
  // approximation above 64 where it is accurate to well under the read noise.
  double Poisson(double mean) {
    if (mean <= 0) return 0;
    if (mean > 64) return std::max(0.0, std::round(mean + std::sqrt(mean) * Gaussian()));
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
  uint64_t state_;
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace toile::sim
