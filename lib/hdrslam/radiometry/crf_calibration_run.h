// hdrslam-calibrate-crf's work as one call: an exposure stack's files in, the CRF file and its optional plot,
// report and outlier mask out, all or nothing under the output rules (README "Using the tools").
#pragma once

#include <filesystem>
#include <optional>

#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

struct CrfCalibrationFiles {
  std::filesystem::path input;     // list file ('path exposure_ms' lines) or sequence directory
  std::filesystem::path output;    // the CRF text file (docs/formats.md)
  std::filesystem::path plot;      // PNG of the curves; empty = none
  std::filesystem::path report;    // JSON report; empty = none
  std::filesystem::path outliers;  // PNG outlier mask; empty = none
  std::filesystem::path compare;   // a reference CRF drawn in the plot; empty = none
  bool overwrite = false;          // replace existing outputs (never an input)
};

struct CrfCalibrationRun {
  CrfCalibrationResult result;             // result.ok false: nothing was written
  std::optional<InverseResponse> reference;  // the --compare curve, read before any pixel
  int num_images = 0;
};

// Checks the output names (extensions; none may be an input: the list, its images, `compare`), reads the stack,
// fits the CRF (CalibrateCrf) and, when the fit is accepted, writes every asked-for output at once. The CRF
// file's header holds the tool's version, the input's name and the provenance time (SOURCE_DATE_EPOCH when set),
// and the fit's line without its duration, so the same inputs give the same file. Errors name their files.
CrfCalibrationRun CalibrateCrfFiles(const CrfCalibrationFiles& files, const CrfCalibrationOptions& options);

}  // namespace hdrslam
