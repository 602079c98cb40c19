// What the CPU running the program offers, for kernels compiled for more than one instruction set and chosen
// at run time (the library itself targets baseline x86-64).
#pragma once

namespace hdrslam {

// Whether the CPU has AVX2 (checked once).
inline bool CpuHasAvx2() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool have = __builtin_cpu_supports("avx2");
  return have;
#else
  return false;
#endif
}

// Whether the CPU has AVX2 and FMA (checked once): tracking's AVX2 kernel also uses FMA.
inline bool CpuHasAvx2Fma() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool have = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return have;
#else
  return false;
#endif
}

}  // namespace hdrslam
