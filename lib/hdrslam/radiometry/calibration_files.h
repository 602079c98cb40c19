// Reading and writing the radiometric calibration files of docs/formats.md, plus importers for the
// ecosystem's formats (radical's .crf/.vgn, TUM monoVO's pcalib.txt/vignette.png).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"

namespace hdrslam {

// Reads an inverse response; the format follows the file: our text format (docs/formats.md), radical's
// binary .crf (magic 0xC4A1FDD9, BGR), or TUM monoVO's pcalib.txt (one row of 256 values for all channels).
// Throws hdrslam::Error naming the file (and line) for missing files, wrong row counts, NaN, decreasing rows.
// A text file without a `valid_range` line gets [1, 254] and a warning.
InverseResponse ReadInverseResponse(const std::filesystem::path& path);

// Writes our text format atomically; `comments` become '#' lines at the top (provenance).
void WriteInverseResponse(const std::filesystem::path& path, const InverseResponse& response,
                          const std::vector<std::string>& comments = {});
// The text WriteInverseResponse writes (for `-o -`: the CRF on stdout).
std::string FormatInverseResponse(const InverseResponse& response, const std::vector<std::string>& comments = {});

// Reads a vignetting map: OpenEXR (R, G, B float), radical's .vgn (nonparametric or polynomial), or
// TUM monoVO's vignette.png (16- or 8-bit, one channel applied to all three). Imported maps are resampled to
// `expected_size` when given (width, height), channels reordered to RGB, and renormalised to maximum 1.
// Our own EXR files must already match `expected_size` and lie in (0, 1]; otherwise hdrslam::Error.
VignettingMap ReadVignetting(const std::filesystem::path& path,
                             std::optional<cv::Size> expected_size = std::nullopt);

// Writes a 32-bit float OpenEXR with channels R, G, B, atomically.
void WriteVignetting(const std::filesystem::path& path, const VignettingMap& map);

}  // namespace hdrslam
