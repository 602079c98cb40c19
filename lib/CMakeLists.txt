# The one shared library every tool links. Sources are picked up per module directory.
file(GLOB_RECURSE HDRSLAM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/*.cc)
file(GLOB_RECURSE HDRSLAM_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/*.h)

# The file readers and what they need, compiled once as an object library: the shared library takes its objects,
# and the fuzz targets and their replay tests (tests/fuzz/) link them alone, so that a sanitizer or libFuzzer
# build of the parsers takes minutes instead of building the whole library (docs/hardening.md "Fuzzing").
set(HDRSLAM_PARSER_SOURCES
  io/camera.cc io/image_io.cc io/klg.cc io/ply.cc io/sequence.cc io/text_table.cc io/trajectory.cc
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
  PRIVATE OpenImageIO::OpenImageIO OpenEXR::OpenEXR Threads::Threads HdrslamOpenCV::videoio ZLIB::ZLIB yaml-cpp)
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

# --- tracking (speed-tracking): the row kernel of slam/tracking.cc is written with selects, not branches, so
# that GCC vectorises it; -fno-trapping-math lets GCC if-convert them (it assumes no FP traps, which nothing here
# relies on; it does not reassociate or change any result). The AVX2 instance is chosen per function.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/tracking.cc PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
# --- end tracking
# --- prediction and preprocessing kernels with a scalar reference or two instances that must give the same bits
# (slam/splat_row.h in prediction.cc, the bilateral row in frame.cc, slam/splat_conics.cc, slam/unit_normals.cc):
# no contraction into FMA, should a build add -mfma or -march (the baseline and AVX2 targets have no FMA, so this
# changes nothing in the default build).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/prediction.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/frame.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# The conics of a block of surfels (slam/splat_conics.cc) and the unit normals (slam/unit_normals.cc) are computed
# with both arms of each select in every lane; GCC vectorises that only without trapping math (it then may
# evaluate a division whose result a select drops) and without errno for sqrt (nothing reads it). Neither
# changes a result. GCC's -O3 cost model also at -O2 (RelWithDebInfo, the tests' build), so that the tests run
# the vectorised code.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/splat_conics.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam/slam/unit_normals.cc PROPERTIES COMPILE_OPTIONS
  "-ffp-contract=off;-fno-trapping-math;-fno-math-errno;$<$<CXX_COMPILER_ID:GNU>:-fvect-cost-model=dynamic>")
