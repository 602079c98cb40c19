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
