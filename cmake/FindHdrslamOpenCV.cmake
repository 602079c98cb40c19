# Finds the OpenCV modules hdrslam uses, one imported target each (HdrslamOpenCV::core, ...).
# Debian installs OpenCVConfig.cmake only with the full libopencv-dev (~480 packages: VTK, Qt, MPI);
# the per-module -dev packages ship headers and libraries, which is all we need.
find_path(HdrslamOpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4)
set(HdrslamOpenCV_MODULES core imgproc photo videoio)  # photo: the CRF benchmark's OpenCV baselines; videoio: webcams
set(_hdrslam_opencv_libs)
foreach(module ${HdrslamOpenCV_MODULES})
  find_library(HdrslamOpenCV_${module}_LIBRARY opencv_${module})
  list(APPEND _hdrslam_opencv_libs HdrslamOpenCV_${module}_LIBRARY)
endforeach()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(HdrslamOpenCV REQUIRED_VARS HdrslamOpenCV_INCLUDE_DIR ${_hdrslam_opencv_libs})
if(HdrslamOpenCV_FOUND)
  foreach(module ${HdrslamOpenCV_MODULES})
    if(NOT TARGET HdrslamOpenCV::${module})
      add_library(HdrslamOpenCV::${module} UNKNOWN IMPORTED)
      set_target_properties(HdrslamOpenCV::${module} PROPERTIES
        IMPORTED_LOCATION "${HdrslamOpenCV_${module}_LIBRARY}"
        INTERFACE_INCLUDE_DIRECTORIES "${HdrslamOpenCV_INCLUDE_DIR}")
    endif()
  endforeach()
endif()
