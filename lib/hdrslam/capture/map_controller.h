// The paper's map-aware exposure controller (section 5) as a capture controller: the SLAM pipeline runs live on
// the frames being recorded, and every next exposure is chosen by eq. (6) from the model's predicted saturation.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>

#include "hdrslam/capture/controller.h"
#include "hdrslam/capture/sources.h"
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

// The files the map controller rectifies with, when given (hdrslam-capture's --map-crf, --map-vignetting).
struct MapCalibrationFiles {
  std::optional<std::filesystem::path> crf, vignetting;
};

// `options` with the calibration the map controller rectifies `source` with (crf, vignetting): the given files
// first, else the synthetic camera's own response and vignetting (`synthetic`, the options a synthetic source was
// opened with; read only when source.info().synthetic), else the source's camera.yaml, else sRGB
// (LoadStreamCalibration). Throws hdrslam::Error, before anything is recorded, for a source without depth and for
// a camera the pipeline cannot take (DenseSlam::CheckInputs).
MapControllerOptions MapControllerOptionsForSource(MapControllerOptions options, const FrameSource& source,
                                                   const MapCalibrationFiles& files,
                                                   const SyntheticSourceOptions& synthetic);
// MakeMapController(MapControllerOptionsForSource(...)).
std::unique_ptr<ExposureController> MakeMapControllerForSource(const MapControllerOptions& options,
                                                               const FrameSource& source,
                                                               const MapCalibrationFiles& files,
                                                               const SyntheticSourceOptions& synthetic);

}  // namespace hdrslam
