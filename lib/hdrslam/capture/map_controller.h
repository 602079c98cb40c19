// The paper's map-aware exposure controller (section 5) as a capture controller: the SLAM pipeline runs live on
// the frames being recorded, and every next exposure is chosen by eq. (6) from the model's predicted saturation.
#pragma once

#include <memory>

#include "hdrslam/capture/controller.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/pipeline.h"

namespace hdrslam {

struct MapControllerOptions {
  SlamOptions slam;      // slam.initial_exposure_ms is the first request
  InverseResponse crf;   // the camera's calibration, for rectification (eq. 2)
  VignettingMap vignetting;
  double gain = 1.0;
  bool Check() const;
};

// The pipeline is built on the first frame from the source's camera. Throws hdrslam::Error from Initial() for a
// source without depth.
std::unique_ptr<ExposureController> MakeMapController(const MapControllerOptions& options);

}  // namespace hdrslam
