# One CTest per *_test.cc file; tests generate their own data (fixed seeds) in a temporary directory.
add_library(hdrslam_test_support STATIC support/test_support.cc support/test_support.h)
target_link_libraries(hdrslam_test_support PUBLIC hdrslam GTest::gtest)
target_include_directories(hdrslam_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
hdrslam_set_warnings(hdrslam_test_support)

file(GLOB_RECURSE HDRSLAM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
list(FILTER HDRSLAM_TEST_SOURCES EXCLUDE REGEX "/bench/")
foreach(source ${HDRSLAM_TEST_SOURCES})
  hdrslam_add_test(${source})
endforeach()
# The kernel tests' scalar references must round every operation like the kernels (lib/CMakeLists.txt).
hdrslam_kernel_sources(FILES slam/splat_row_kernel_test.cc slam/splat_conics_kernel_test.cc
  slam/unit_normals_kernel_test.cc slam/bilateral_row_kernel_test.cc SAME_BITS)

# The export and image IO tests read the EXR outputs back through OpenImageIO itself (channel names, per-channel
# types); the stack input tests write EXIF-tagged images with it (support/exif_images.h).
foreach(target export_model_export_test export_hdr_merge_test tools_export_test io_image_io_test io_stack_input_test
               radiometry_crf_inputs_test tools_crf_inputs_test)
  if(TARGET ${target})
    target_link_libraries(${target} PRIVATE OpenImageIO::OpenImageIO)
  endif()
endforeach()
# The Open3D round trip runs Debian's python3-open3d, installed for the system interpreter, which a pyenv or
# venv python3 earlier on PATH would hide.
find_program(HDRSLAM_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(HDRSLAM_SYSTEM_PYTHON3)
  foreach(test export/model_export_test export/mesh_export_test export/mesh_texture_test tools/open3d_baseline_test)
    set_property(TEST ${test} APPEND PROPERTY ENVIRONMENT "HDRSLAM_PYTHON3=${HDRSLAM_SYSTEM_PYTHON3}")
  endforeach()
endif()
# Without python3-open3d the Open3D baseline's test skips itself; CTest then says so instead of "Passed".
set_tests_properties(tools/open3d_baseline_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
# tool_common_cli_test calls the tools' shared code (tools/tool_common.h) directly, without an executable.
if(TARGET tools_tool_common_cli_test)
  target_link_libraries(tools_tool_common_cli_test PRIVATE hdrslam_tool_common)
endif()

# The layers of lib/hdrslam (docs/architecture.md "Layers"): every include points to the same module or a lower
# rank. The self-test runs the check on a made-up tree with one violation of each kind, so a check that finds
# nothing cannot pass unnoticed.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME layering/includes
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.py
                 ${PROJECT_SOURCE_DIR}/lib/hdrslam)
add_test(NAME layering/self_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.py --self-test)
