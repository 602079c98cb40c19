// The INPUT forms of an exposure stack that hdrslam-calibrate-crf and hdrslam-export merge take (docs/formats.md
// "Exposure stack input"): a list file, a list on stdin, a recorded stack directory, a directory of images, or
// three or more image files whose exposure comes from their EXIF metadata.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <string>
#include <vector>

#include "hdrslam/io/sequence.h"

namespace hdrslam {

struct StackInput {
  // One list file ('path exposure' lines), "-" (a list on stdin), one directory (rgb.txt + exposure.txt, or
  // images), or >= 3 image files.
  std::vector<std::filesystem::path> paths;
  ExposureUnit unit = ExposureUnit::kMilliseconds;  // of a list's second column (stdin's too)
};

// The name a list on stdin goes by in messages and reports.
inline const std::filesystem::path kStdinName = "<stdin>";

// True for the extensions of the images a stack may hold without a list: .jpg .jpeg .png .tif .tiff, and camera
// RAW extensions (.cr2 .nef .arw .dng ...) so that such a file is refused by name instead of skipped.
bool IsStackImageFile(const std::filesystem::path& path);

// Resolves the input to a stack (no pixels read). `in` is read for "-"; its relative paths are taken from the
// working directory. Throws hdrslam::Error naming the file for every malformed input.
ExposureStack ReadStackInput(const StackInput& input, std::istream& in);

// A stack of images whose exposure comes from metadata: the relative exposure, in ms at the first image's
// aperture and ISO 100, is ExposureTime * 1000 * (ISO / 100) * (N0 / N)^2. A missing FNumber or
// Exif:ISOSpeedRatings counts as constant (one warning for the stack); a missing ExposureTime, a RAW file or an
// image of other than 8 bits per channel is an error naming the file; a change of aperture is warned about.
ExposureStack ExposureStackFromMetadata(const std::vector<std::filesystem::path>& images,
                                        const std::filesystem::path& source);

// The input as one name for messages and the CRF file's header: the list or directory, or "FIRST (+N images)".
std::string StackInputName(const StackInput& input);

}  // namespace hdrslam
