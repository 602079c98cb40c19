// What the CPU running the program offers, and the macros of the SIMD kernels compiled for more than one
// instruction set and chosen at run time (the library itself targets baseline x86-64).
//
// How to add a kernel (docs/architecture.md "SIMD kernels and their dispatch"):
//  - lib/hdrslam/<module>/kernels/<name>_kernel.h declares, in namespace hdrslam::internal, the dispatching entry
//    <Name>, the portable instance <Name>Baseline (or <Name>Scalar), and the x86 instances (<Name>Avx2, ...)
//    inside `#if HDRSLAM_X86_KERNELS`.
//  - <name>_kernel.cc holds the body once, as a HDRSLAM_ALWAYS_INLINE function, the instances that call it (the
//    x86 ones inside `#if HDRSLAM_X86_KERNELS`, marked HDRSLAM_TARGET_AVX2, HDRSLAM_TARGET_AVX2_FMA or
//    HDRSLAM_TARGET_AVX512), and the entry, which tests KernelIsaAvailable widest first, also inside
//    `#if HDRSLAM_X86_KERNELS`, and otherwise runs the baseline instance.
//  - lib/CMakeLists.txt lists the .cc in hdrslam_kernel_sources() (cmake/HdrslamKernels.cmake) with the flags it
//    needs (SAME_BITS, SELECTS, VECTORISE); that also puts it in hdrslam_kernels_portable, the object library
//    that compiles every kernel with HDRSLAM_X86_KERNELS off, so that the fallback is known to compile.
//  - tests/<module>/<name>_kernel_test.cc checks the instances against each other or a scalar reference.
#pragma once

// HDRSLAM_X86_KERNELS: 1 where the x86 instances are built (an x86 target, and not the CMake option
// HDRSLAM_X86_KERNELS=OFF, which defines HDRSLAM_NO_X86_KERNELS), else 0: then every kernel runs its portable
// instance, and the target macros below are empty.
#if (defined(__x86_64__) || defined(__i386__)) && !defined(HDRSLAM_NO_X86_KERNELS)
#define HDRSLAM_X86_KERNELS 1
// An instance compiled for AVX2 (per function: the rest of its file keeps the baseline ISA). No FMA, so that it
// rounds every operation like the baseline instance.
#define HDRSLAM_TARGET_AVX2 __attribute__((target("avx2")))
// An instance compiled for AVX2 and FMA; tune=haswell makes GCC 12 emit hardware gathers, which its generic
// tuning emulates with scalar loads. Its results differ from the baseline instance's in the last bits.
#define HDRSLAM_TARGET_AVX2_FMA __attribute__((target("avx2,fma,tune=haswell")))
// An instance compiled for AVX-512 (F, VL, BW, DQ: Intel since Skylake-SP, AMD since Zen 4) with 512-bit vectors (GCC's tuning for
// those CPUs prefers 256). Its file's -ffp-contract=off (SAME_BITS) keeps it free of FMA, so it rounds like the
// baseline instance.
#define HDRSLAM_TARGET_AVX512 __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,prefer-vector-width=512")))
// AVX-512 with FMA, for a kernel whose AVX2 instance is HDRSLAM_TARGET_AVX2_FMA: GCC contracts the same
// expressions into FMA, so the two round alike (the kernel's test checks it bit for bit). tune=icelake-server,
// like the AVX2 instance's tune=haswell, makes GCC 12 emit hardware gathers.
#define HDRSLAM_TARGET_AVX512_FMA \
  __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,fma,prefer-vector-width=512,tune=icelake-server")))
#else
#define HDRSLAM_X86_KERNELS 0
#define HDRSLAM_TARGET_AVX2
#define HDRSLAM_TARGET_AVX2_FMA
#define HDRSLAM_TARGET_AVX512
#define HDRSLAM_TARGET_AVX512_FMA
#endif

// A kernel's body, inlined into each instance so that it is compiled for each instance's target (GCC does not
// inline a function of another target by itself).
#if defined(__GNUC__)
#define HDRSLAM_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define HDRSLAM_ALWAYS_INLINE inline
#endif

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

// Whether the CPU (and the OS, which must save the 512-bit registers) has AVX-512 F, VL, BW and DQ (checked once).
inline bool CpuHasAvx512() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool have = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                           __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq");
  return have;
#else
  return false;
#endif
}

// The instruction sets a kernel has instances for.
enum class KernelIsa { kBaseline, kAvx2, kAvx2Fma, kAvx512 };

// The dispatch test: whether this build has the instances for `isa` and the CPU runs them. Always true for
// kBaseline; false for the others where HDRSLAM_X86_KERNELS is 0.
inline bool KernelIsaAvailable(KernelIsa isa) {
  switch (isa) {
    case KernelIsa::kBaseline: return true;
    case KernelIsa::kAvx2: return HDRSLAM_X86_KERNELS && CpuHasAvx2();
    case KernelIsa::kAvx2Fma: return HDRSLAM_X86_KERNELS && CpuHasAvx2Fma();
    case KernelIsa::kAvx512: return HDRSLAM_X86_KERNELS && CpuHasAvx512();
  }
  return false;
}

}  // namespace hdrslam
