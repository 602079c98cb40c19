# The SIMD kernels (lib/hdrslam/<module>/kernels/, util/cpu_features.h): the one place that gives their files
# the compile flags they need, so that no other file of the library gets them.
#
# hdrslam_kernel_sources(FILES file... [SAME_BITS] [SELECTS] [VECTORISE])
#   SAME_BITS  -ffp-contract=off: the kernel's instances (or its scalar reference) must give the same bits, so
#              no multiply-add may be contracted into an FMA, should a build add -mfma or -march. The baseline
#              and AVX2 targets have no FMA, so this changes nothing in the default build.
#   SELECTS    -fno-trapping-math: GCC if-converts the kernel's selects (it then may evaluate a division whose
#              result a select drops); nothing here relies on FP traps, and no result changes.
#   VECTORISE  -fno-math-errno (nothing reads errno after sqrt) and, for GCC, its -O3 vector cost model also at
#              -O2 (RelWithDebInfo, the tests' build), so that the tests run the vectorised code. No result changes.
# The files are also appended to HDRSLAM_KERNEL_SOURCES in the caller's scope, for hdrslam_kernels_portable.
function(hdrslam_kernel_sources)
  cmake_parse_arguments(PARSE_ARGV 0 arg "SAME_BITS;SELECTS;VECTORISE" "" "FILES")
  if(NOT arg_FILES OR arg_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "hdrslam_kernel_sources: FILES file... [SAME_BITS] [SELECTS] [VECTORISE]")
  endif()
  set(options "")
  if(arg_SAME_BITS)
    list(APPEND options -ffp-contract=off)
  endif()
  if(arg_SELECTS)
    list(APPEND options -fno-trapping-math)
  endif()
  if(arg_VECTORISE)
    list(APPEND options -fno-math-errno $<$<CXX_COMPILER_ID:GNU>:-fvect-cost-model=dynamic>)
  endif()
  if(options)
    set_source_files_properties(${arg_FILES} PROPERTIES COMPILE_OPTIONS "${options}")
  endif()
  set(HDRSLAM_KERNEL_SOURCES ${HDRSLAM_KERNEL_SOURCES} ${arg_FILES} PARENT_SCOPE)
endfunction()
