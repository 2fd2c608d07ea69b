#pragma once
// A small, portable, seeded random generator (xoshiro256**, seeded by SplitMix64), so that
// the same seed gives the same numbers on every compiler and standard library (the
// distributions of <random> are implementation-defined). Used by synthetic data, RANSAC and
// k-means; per-item streams come from DeriveSeed(seed, index), independent of thread order.

#include <cstdint>

namespace vloc {

// Mixes a seed with an index/salt into a new, well-spread seed.
uint64_t DeriveSeed(uint64_t seed, uint64_t index);

class Random {
 public:
  explicit Random(uint64_t seed);
  uint64_t Next();
  double Uniform();                      // [0, 1)
  double Uniform(double lo, double hi);  // [lo, hi)
  int Int(int n);                        // [0, n), n > 0
  int Int(int lo, int hi);               // [lo, hi]
  bool Bernoulli(double p);
  double Normal();  // standard normal (Box-Muller)
  double Normal(double mean, double sigma);

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace vloc
