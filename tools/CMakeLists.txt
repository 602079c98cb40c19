# Thin executables: each binds CLI11 flags to a library options struct and calls one library function.
add_library(hdrslam_tool_common STATIC tool_common.cc tool_common.h flag_errors.cc flag_errors.h capture_cli.cc
  capture_cli.h capture_commands_cli.cc capture_commands_cli.h slam_cli.cc slam_cli.h evaluate_cli.cc evaluate_cli.h
  export_cli.cc export_cli.h export_mesh_cli.cc export_mesh_cli.h
  evaluate_mesh_cli.cc evaluate_mesh_cli.h loop_cli.cc loop_cli.h)
target_link_libraries(hdrslam_tool_common PUBLIC hdrslam CLI11::CLI11)
target_include_directories(hdrslam_tool_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
hdrslam_set_warnings(hdrslam_tool_common)

file(GLOB HDRSLAM_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/hdrslam-*.cc)
foreach(source ${HDRSLAM_TOOL_SOURCES})
  get_filename_component(file ${source} NAME_WE)
  string(REPLACE "hdrslam-" "" name ${file})
  hdrslam_add_tool(${name} ${source})
endforeach()
