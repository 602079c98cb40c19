# Small helpers shared by lib/, tools/ and tests/.

# Warnings for project code only (third-party headers are SYSTEM includes).
function(hdrslam_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  # GCC 12 reports false -Wrestrict errors inside libstdc++'s string concatenation at -O3 (GCC PR 105651).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
     AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  # HDRSLAM_SANITIZE (docs/hardening.md): ASan + UBSan, any UB report aborts the process (so a test fails);
  # no -Werror there: the instrumentation changes what GCC's optimiser-dependent warnings see.
  # HDRSLAM_FUZZ (clang): every object gets libFuzzer's coverage instrumentation and ASan + UBSan; only the
  # fuzz executables link libFuzzer itself (-fsanitize=fuzzer, tests/fuzz/CMakeLists.txt).
  if(HDRSLAM_FUZZ)
    set(fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_compile_options(${target} PRIVATE ${fuzz_flags})
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  elseif(HDRSLAM_SANITIZE)
    set(sanitize_flags -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_compile_options(${target} PRIVATE ${sanitize_flags})
    target_link_options(${target} PRIVATE ${sanitize_flags})
  else()
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# hdrslam_add_tool(NAME SOURCE): an executable hdrslam-NAME linked to the library and the CLI helpers.
function(hdrslam_add_tool name source)
  add_executable(hdrslam-${name} ${source})
  target_link_libraries(hdrslam-${name} PRIVATE hdrslam_tool_common)
  hdrslam_set_warnings(hdrslam-${name})
  install(TARGETS hdrslam-${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

# hdrslam_add_test(SOURCE): one GoogleTest executable and one CTest per test file.
function(hdrslam_add_test source)
  get_filename_component(name ${source} NAME_WE)
  get_filename_component(dir ${source} DIRECTORY)
  get_filename_component(module ${dir} NAME)
  set(target ${module}_${name})
  add_executable(${target} ${source})
  target_link_libraries(${target} PRIVATE hdrslam hdrslam_test_support GTest::gtest_main GTest::gmock)
  hdrslam_set_warnings(${target})
  add_test(NAME ${module}/${name} COMMAND ${target} --gtest_color=no)
  set_tests_properties(${module}/${name} PROPERTIES
    ENVIRONMENT "HDRSLAM_TOOLS_DIR=${PROJECT_BINARY_DIR}/tools;HDRSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  # Under the sanitizers, the third-party leaks of tests/fuzz/lsan.supp (OpenImageIO, libgphoto2, OpenNI2's
  # drivers) are suppressed for every test and the tools it runs, which inherit the environment.
  if(HDRSLAM_SANITIZE)
    set_property(TEST ${module}/${name} APPEND PROPERTY ENVIRONMENT
                 "LSAN_OPTIONS=suppressions=${PROJECT_SOURCE_DIR}/tests/fuzz/lsan.supp")
  endif()
endfunction()
