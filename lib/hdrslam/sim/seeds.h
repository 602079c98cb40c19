// Seed mixing for the simulator: independent, reproducible random streams per (seed, shot, row, purpose), so
// results depend on what is simulated and never on call order or thread count.
#pragma once

#include <bit>
#include <cstdint>

namespace hdrslam {

// One step of splitmix64 (Steele, Lea, Flood 2014): a bijective, well-avalanched 64-bit mix.
constexpr std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// A seed for the stream `value` derived from `seed`.
constexpr std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t value) {
  return SplitMix64(SplitMix64(seed) ^ value);
}

// The bits of a double, with -0 read as +0 (so that equal values give equal seeds).
inline std::uint64_t SeedBits(double value) { return std::bit_cast<std::uint64_t>(value == 0.0 ? 0.0 : value); }

}  // namespace hdrslam
