// The random draws of every bootstrap: splitmix64 (Steele, Lea, Flood 2014),
// fixed integer arithmetic, so the same draws everywhere, unlike the std::
// distributions whose algorithms differ between standard libraries.
#pragma once
#include <cstddef>
#include <cstdint>

namespace slipfork {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n); the modulo bias, below n / 2^64, is far beneath anything a bootstrap sees.
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }

 private:
  std::uint64_t state_;
};

}  // namespace slipfork
