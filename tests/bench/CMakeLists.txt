# Benchmark programs: each prints its figures with any baseline run side by side in the same run.
file(GLOB HDRSLAM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(source ${HDRSLAM_BENCH_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE hdrslam HdrslamOpenCV::photo Ceres::ceres)
  hdrslam_set_warnings(${name})
endforeach()
