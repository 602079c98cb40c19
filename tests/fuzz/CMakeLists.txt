# Fuzz targets of the file readers, one per format (docs/hardening.md "Fuzzing"). Each fuzz_<name>.cc defines
# LLVMFuzzerTestOneInput and links only the parser objects (lib/CMakeLists.txt: hdrslam_parsers).
#   HDRSLAM_FUZZ=ON (clang): fuzz_<name>, a libFuzzer executable; scripts/fuzz builds and runs them.
#   otherwise: replay_<name> (replay_main.cc) and the CTest fuzz/replay_<name>, which runs the seed corpus
#   corpus/<name>/ and the past findings regression/<name>/ through the target; under HDRSLAM_SANITIZE this is
#   a sanitizer check of the readers that builds in minutes: ninja hdrslam_fuzz_replay_all && ctest -R fuzz/
set(HDRSLAM_FUZZ_TARGETS crf vignetting camera_yaml trajectory sequence bracketed exposure_list ply mesh_ply scene
  klg)

# Regenerates the seed corpus with the library's own writers: hdrslam_fuzz_seeds tests/fuzz/corpus
add_executable(hdrslam_fuzz_seeds make_seeds.cc fuzz_support.h)
target_link_libraries(hdrslam_fuzz_seeds PRIVATE hdrslam_parsers)
hdrslam_set_warnings(hdrslam_fuzz_seeds)

if(HDRSLAM_FUZZ)
  add_custom_target(hdrslam_fuzz_all)
  foreach(name ${HDRSLAM_FUZZ_TARGETS})
    add_executable(fuzz_${name} fuzz_${name}.cc fuzz_support.h)
    target_link_libraries(fuzz_${name} PRIVATE hdrslam_parsers)
    hdrslam_set_warnings(fuzz_${name})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(hdrslam_fuzz_all fuzz_${name})
  endforeach()
  return()
endif()

add_custom_target(hdrslam_fuzz_replay_all)
add_library(hdrslam_fuzz_replay_main OBJECT replay_main.cc)
hdrslam_set_warnings(hdrslam_fuzz_replay_main)
foreach(name ${HDRSLAM_FUZZ_TARGETS})
  add_executable(replay_${name} fuzz_${name}.cc fuzz_support.h)
  target_link_libraries(replay_${name} PRIVATE hdrslam_parsers hdrslam_fuzz_replay_main)
  hdrslam_set_warnings(replay_${name})
  add_dependencies(hdrslam_fuzz_replay_all replay_${name})
  add_test(NAME fuzz/replay_${name}
           COMMAND replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_SOURCE_DIR}/regression/${name})
  # lsan.supp: a third-party leak on corrupt PNGs (only matters under HDRSLAM_SANITIZE with detect_leaks=1).
  set_tests_properties(fuzz/replay_${name} PROPERTIES
    ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")
endforeach()
