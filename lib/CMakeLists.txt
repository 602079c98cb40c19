# The one shared library every tool links. Sources are picked up per module directory.
file(GLOB_RECURSE HDRSLAM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/*.cc)
file(GLOB_RECURSE HDRSLAM_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/*.h)

# The file readers and what they need, compiled once as an object library: the shared library takes its objects,
# and the fuzz targets and their replay tests (tests/fuzz/) link them alone, so that a sanitizer or libFuzzer
# build of the parsers takes minutes instead of building the whole library (docs/hardening.md "Fuzzing").
set(HDRSLAM_PARSER_SOURCES
  io/camera.cc io/image_io.cc io/klg.cc io/mesh_ply.cc io/ply.cc io/sequence.cc io/text_table.cc io/trajectory.cc
  io/yaml_file.cc radiometry/calibration_files.cc radiometry/response.cc radiometry/vignetting.cc
  geometry/rigid.cc sim/builtin_scenes.cc sim/scene_description.cc util/atomic_file.cc util/error.cc util/input_file.cc
  util/output_paths.cc util/provenance.cc)
list(TRANSFORM HDRSLAM_PARSER_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/)
list(REMOVE_ITEM HDRSLAM_SOURCES ${HDRSLAM_PARSER_SOURCES})
add_library(hdrslam_parsers OBJECT ${HDRSLAM_PARSER_SOURCES})
target_include_directories(hdrslam_parsers PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(hdrslam_parsers
  PUBLIC Eigen3::Eigen HdrslamOpenCV::core HdrslamOpenCV::imgproc spdlog::spdlog
  PRIVATE OpenImageIO::OpenImageIO OpenEXR::OpenEXR ZLIB::ZLIB yaml-cpp)
hdrslam_set_warnings(hdrslam_parsers)

add_library(hdrslam SHARED ${HDRSLAM_SOURCES} ${HDRSLAM_HEADERS} $<TARGET_OBJECTS:hdrslam_parsers>)
add_library(hdrslam::hdrslam ALIAS hdrslam)
target_include_directories(hdrslam PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(hdrslam
  PUBLIC Eigen3::Eigen Ceres::ceres HdrslamOpenCV::core HdrslamOpenCV::imgproc spdlog::spdlog nlohmann_json::nlohmann_json
  PRIVATE OpenImageIO::OpenImageIO OpenEXR::OpenEXR Threads::Threads HdrslamOpenCV::videoio HdrslamOpenCV::photo ZLIB::ZLIB
  yaml-cpp OpenVDB::openvdb)  # photo: AlignMTB (radiometry/exposure_stack.cc); OpenVDB: export/mesh_surface.cc
if(HDRSLAM_HAVE_OPENNI2)
  target_link_libraries(hdrslam PRIVATE OpenNI2::OpenNI2)
  target_compile_definitions(hdrslam PRIVATE HDRSLAM_HAVE_OPENNI2)
endif()
configure_file(${PROJECT_SOURCE_DIR}/cmake/version.h.in ${PROJECT_BINARY_DIR}/include/hdrslam/version.h @ONLY)
target_include_directories(hdrslam PUBLIC $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
install(FILES ${PROJECT_BINARY_DIR}/include/hdrslam/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/hdrslam)
hdrslam_set_warnings(hdrslam)
set_target_properties(hdrslam PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
install(TARGETS hdrslam EXPORT hdrslamTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
# yaml_file.h and oiio_error.h are the readers' own helpers and include yaml-cpp and OpenImageIO, private
# dependencies: not installed.
install(DIRECTORY hdrslam DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h"
  PATTERN "yaml_file.h" EXCLUDE PATTERN "oiio_error.h" EXCLUDE)

# The SIMD kernels (util/cpu_features.h says how to add one), each with the flags it needs
# (cmake/HdrslamKernels.cmake says what each does and why none changes a result); no other file gets them.
set(HDRSLAM_KERNEL_SOURCES "")
set(kernels ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/kernels)
# The splat row's SSE2 lanes and the bilateral row's two instances must round like their scalar references.
hdrslam_kernel_sources(FILES ${kernels}/splat_row_kernel.cc ${kernels}/bilateral_row_kernel.cc SAME_BITS)
# The conics of a block of surfels and the unit normals compute both arms of each select in every lane.
hdrslam_kernel_sources(FILES ${kernels}/splat_conics_kernel.cc ${kernels}/unit_normals_kernel.cc
  SAME_BITS SELECTS VECTORISE)
# Tracking's row: selects, not branches; its AVX2 instance contracts into FMA by design, so no SAME_BITS.
hdrslam_kernel_sources(FILES ${kernels}/tracking_row_kernel.cc SELECTS)
if(NOT HDRSLAM_X86_KERNELS)
  target_compile_definitions(hdrslam PUBLIC HDRSLAM_NO_X86_KERNELS)
endif()
# The kernels and their dispatch once more without the x86 instances, as the CMake option
# HDRSLAM_X86_KERNELS=OFF or a non-x86 target builds them: compiled by every build (scripts/test), linked into
# nothing, so that the portable fallback is known to compile.
add_library(hdrslam_kernels_portable OBJECT ${HDRSLAM_KERNEL_SOURCES})
target_compile_definitions(hdrslam_kernels_portable PRIVATE HDRSLAM_NO_X86_KERNELS)
target_include_directories(hdrslam_kernels_portable PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hdrslam_kernels_portable PRIVATE Eigen3::Eigen)
hdrslam_set_warnings(hdrslam_kernels_portable)
