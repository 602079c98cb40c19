# hdrslam: radiometric calibration and HDR-colour surfel SLAM for RGB-D cameras (CPU only).
cmake_minimum_required(VERSION 3.22)
project(hdrslam VERSION 0.1.0 LANGUAGES CXX)

option(HDRSLAM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(HDRSLAM_BUILD_BENCHMARKS "Build the benchmark programs" ON)
option(HDRSLAM_SANITIZE "Build with AddressSanitizer + UBSan (disables -Werror)" OFF)
option(HDRSLAM_X86_KERNELS "Build the x86 (SSE2, AVX2) instances of the SIMD kernels; OFF: only their portable ones" ON)
option(HDRSLAM_FUZZ "libFuzzer targets of the file readers (clang only; build just hdrslam_fuzz_all, see scripts/fuzz)" OFF)
set(HDRSLAM_WITH_OPENNI2 AUTO CACHE STRING "RGB-D camera capture through OpenNI2: AUTO (if found), ON (required), OFF")
set_property(CACHE HDRSLAM_WITH_OPENNI2 PROPERTY STRINGS AUTO ON OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(HDRSLAM_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "HDRSLAM_FUZZ=ON needs clang (libFuzzer), e.g. -DCMAKE_CXX_COMPILER=clang++-14; see scripts/fuzz")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
# Installed tools find the installed library relative to themselves.
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(HdrslamHelpers)
include(HdrslamKernels)

find_package(Threads REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.0 REQUIRED)
find_package(HdrslamOpenCV REQUIRED)  # core imgproc photo videoio (Debian ships no OpenCVConfig without libopencv-dev)
find_package(OpenImageIO REQUIRED CONFIG)
find_package(OpenEXR REQUIRED CONFIG)
find_package(spdlog REQUIRED CONFIG)
find_package(nlohmann_json 3 REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(ZLIB REQUIRED)  # .klg logs: zlib-compressed depth
find_package(yaml-cpp 0.7 REQUIRED CONFIG)  # camera.yaml, scene files (io/yaml_file.h); 0.7: nesting depth limit
# The mesh export (export/mesh_surface.cc): Debian's libopenvdb-dev ships its find module beside the library, not
# on CMake's module path; it is looked up there for this one call (its FindOpenEXR/FindTBB must not shadow others).
find_path(HDRSLAM_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB share/cmake/OpenVDB)
set(hdrslam_saved_module_path ${CMAKE_MODULE_PATH})
list(APPEND CMAKE_MODULE_PATH ${HDRSLAM_OPENVDB_MODULE_DIR})
find_package(OpenVDB 10 REQUIRED COMPONENTS openvdb)  # Debian: libopenvdb-dev libboost-dev libboost-iostreams-dev
set(CMAKE_MODULE_PATH ${hdrslam_saved_module_path})
set(HDRSLAM_HAVE_OPENNI2 OFF)
if(HDRSLAM_WITH_OPENNI2 STREQUAL "ON" OR HDRSLAM_WITH_OPENNI2 STREQUAL "AUTO")
  find_package(OpenNI2)
  if(OpenNI2_FOUND)
    set(HDRSLAM_HAVE_OPENNI2 ON)
  elseif(HDRSLAM_WITH_OPENNI2 STREQUAL "ON")
    message(FATAL_ERROR "HDRSLAM_WITH_OPENNI2=ON but OpenNI2 was not found (Debian: apt install libopenni2-dev)")
  endif()
elseif(NOT HDRSLAM_WITH_OPENNI2 STREQUAL "OFF")
  message(FATAL_ERROR "HDRSLAM_WITH_OPENNI2 must be AUTO, ON or OFF (got '${HDRSLAM_WITH_OPENNI2}')")
endif()
message(STATUS "hdrslam: OpenNI2 camera source ${HDRSLAM_HAVE_OPENNI2} (HDRSLAM_WITH_OPENNI2=${HDRSLAM_WITH_OPENNI2})")

add_subdirectory(lib)
add_subdirectory(tools)

if(HDRSLAM_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED CONFIG)
  add_subdirectory(tests)
endif()
# The fuzz targets (HDRSLAM_FUZZ) or, in a normal or sanitizer build, their replay tests.
if(HDRSLAM_BUILD_TESTS OR HDRSLAM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(HDRSLAM_BUILD_BENCHMARKS)
  add_subdirectory(tests/bench)
endif()

# Package config so another project can find_package(hdrslam).
include(CMakePackageConfigHelpers)
set(HDRSLAM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/hdrslam)
install(EXPORT hdrslamTargets NAMESPACE hdrslam:: DESTINATION ${HDRSLAM_CMAKE_DIR})
configure_package_config_file(cmake/hdrslamConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/hdrslamConfig.cmake INSTALL_DESTINATION ${HDRSLAM_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/hdrslamConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/hdrslamConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/hdrslamConfigVersion.cmake cmake/FindHdrslamOpenCV.cmake
  DESTINATION ${HDRSLAM_CMAKE_DIR})
install(DIRECTORY calib_data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/hdrslam/calib_data)
