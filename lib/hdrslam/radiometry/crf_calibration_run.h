// hdrslam-calibrate-crf's work as one call: an exposure stack's files in, the CRF file and its optional plot,
// report and outlier mask out, all or nothing under the output rules (README "Using the tools").
#pragma once

#include <filesystem>
#include <iosfwd>
#include <optional>

#include "hdrslam/io/stack_input.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/exposure_stack.h"
#include "hdrslam/radiometry/response.h"

namespace hdrslam {

struct CrfCalibrationFiles {
  StackInput input;                // list file, '-' (a list on stdin), directory, or >= 3 images (EXIF)
  std::filesystem::path output;    // the CRF text file (docs/formats.md); "-" = stdout
  std::filesystem::path plot;      // PNG of the curves; empty = none
  std::filesystem::path report;    // JSON report; empty = none
  std::filesystem::path outliers;  // PNG outlier mask; empty = none
  std::filesystem::path compare;   // a reference CRF drawn in the plot; empty = none
  bool overwrite = false;          // replace existing outputs (never an input)
  bool align = false;              // register a hand-held bracket (AlignMTB) and fit the images' common area
  StackAlignmentOptions alignment;
};

struct CrfCalibrationRun {
  CrfCalibrationResult result;             // result.ok false: nothing was written
  std::optional<InverseResponse> reference;  // the --compare curve, read before any pixel
  std::optional<StackAlignment> alignment;   // with files.align
  int num_images = 0;
};

// Checks the output names (extensions; none may be an input: the list, its images, `compare`), reads the stack,
// fits the CRF (CalibrateCrf) and, when the fit is accepted, writes every asked-for output at once. The CRF
// file's header holds the tool's version, the input's name and the provenance time (SOURCE_DATE_EPOCH when set),
// and the fit's line without its duration, so the same inputs give the same file. Errors name their files.
// With `align`, the fit sees the images' common area after AlignMTB's shifts (what a shift brought in from outside
// an image is left out), and the outlier mask is that area's, placed in the reference image's frame. A list on
// stdin ("-") is read from `in`; the CRF for output "-" goes to `out`, after the files are committed.
CrfCalibrationRun CalibrateCrfFiles(const CrfCalibrationFiles& files, const CrfCalibrationOptions& options,
                                    std::istream& in, std::ostream& out);

}  // namespace hdrslam
