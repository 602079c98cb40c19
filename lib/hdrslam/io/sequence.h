// Sequence directories (a superset of the TUM RGB-D layout), bracketed directories and exposure-stack
// list files, exactly as docs/formats.md specifies them.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/util/enum_names.h"

namespace hdrslam {

// One `timestamp path` line of rgb.txt / depth.txt.
struct TimedPath {
  double timestamp = 0.0;     // seconds
  std::filesystem::path path;  // absolute (resolved against the index file's directory)
  int line = 0;               // line in the index file, for messages
};

struct ExposureRecord {
  double timestamp = 0.0;    // seconds
  double exposure_ms = 0.0;  // > 0
  double gain = 1.0;         // linear factor: L = U(I) / (t gain V)
};

// One associated RGB-D frame of a sequence.
struct SequenceFrame {
  double timestamp = 0.0;  // the rgb timestamp
  std::filesystem::path rgb;
  std::optional<std::filesystem::path> depth;  // nearest depth within 20 ms
  std::optional<ExposureRecord> exposure;       // absent = unknown exposure
  std::optional<Eigen::Isometry3d> world_from_camera;  // from groundtruth.txt (nearest within 20 ms)
};

struct Sequence {
  std::filesystem::path directory;
  CameraInfo camera;
  std::vector<SequenceFrame> frames;
  bool has_exposures = false;   // exposure.txt present
  bool has_groundtruth = false; // groundtruth.txt present
};

struct SequenceReadOptions {
  std::optional<std::string> camera_preset;  // "fr1" | "fr2" | "fr3" when camera.yaml is absent
  double max_association_s = 0.020;          // rgb <-> depth / pose association window
  bool require_depth = false;
  bool Check() const;
};

// Reads and validates a sequence directory; throws hdrslam::Error naming the file and line.
Sequence ReadSequence(const std::filesystem::path& directory, const SequenceReadOptions& options = {});

// A `timestamp path` index (rgb.txt, depth.txt); a torn last line is dropped with a warning.
std::vector<TimedPath> ReadTimedPathIndex(const std::filesystem::path& index_file);
// exposure.txt: `timestamp exposure_ms [gain]`.
std::vector<ExposureRecord> ReadExposureIndex(const std::filesystem::path& exposure_file);

// Writers used by the simulator and capture (atomic).
void WriteTimedPathIndex(const std::filesystem::path& index_file, const std::vector<TimedPath>& entries,
                         const std::string& header_comment);
void WriteExposureIndex(const std::filesystem::path& exposure_file, const std::vector<ExposureRecord>& records);

// Bracketed directory: brackets.txt with `timestamp exposure_ms path` (several exposures per timestamp).
struct BracketedShot {
  double exposure_ms = 0.0;
  std::filesystem::path rgb;
};
struct BracketedFrame {
  double timestamp = 0.0;
  std::vector<BracketedShot> shots;  // sorted by exposure
  std::optional<std::filesystem::path> depth;
  std::optional<Eigen::Isometry3d> world_from_camera;
};
struct BracketedSequence {
  std::filesystem::path directory;
  CameraInfo camera;
  std::vector<BracketedFrame> frames;
};
BracketedSequence ReadBracketed(const std::filesystem::path& directory, const SequenceReadOptions& options = {});

// An exposure stack for CRF calibration: a list file (`path exposure_ms` lines, paths relative to the
// list) or a sequence directory recorded by a static camera (rgb.txt + exposure.txt).
struct StackImage {
  std::filesystem::path path;
  double exposure_ms = 0.0;
  int line = 0;  // line in the list file (0 for sequence directories)
};
struct ExposureStack {
  std::filesystem::path source;  // the list file or directory
  std::vector<StackImage> images;
};
// The unit of a list file's second column: milliseconds (the format's own), or seconds as a number or a shutter
// fraction "1/250" (photographers' notes). exposure.txt of a directory is always milliseconds.
enum class ExposureUnit { kMilliseconds, kSeconds };
inline constexpr EnumName<ExposureUnit> kExposureUnitNames[] = {{ExposureUnit::kMilliseconds, "ms"},
                                                                {ExposureUnit::kSeconds, "s"}};
// Throws for missing files, non-positive exposure times and malformed lines; does not read pixels.
ExposureStack ReadExposureStack(const std::filesystem::path& list_or_directory,
                                ExposureUnit unit = ExposureUnit::kMilliseconds);
// A list file's text read already (stdin, docs/formats.md): `name` stands for the file in messages and as the
// stack's source, relative paths are taken from `directory` (the working directory for stdin).
ExposureStack ReadExposureListText(const std::string& text, const std::filesystem::path& name,
                                   const std::filesystem::path& directory,
                                   ExposureUnit unit = ExposureUnit::kMilliseconds);
// Writes a list file (paths written relative to the list's directory), atomically.
void WriteExposureList(const std::filesystem::path& list_file, const std::vector<StackImage>& images);

}  // namespace hdrslam
