// The inputs hdrslam-reconstruct reads as-is, behind one frame stream: sequence directories (docs/formats.md,
// a superset of TUM RGB-D, so TUM sequences read directly with a camera preset) and ElasticFusion's .klg logs.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hdrslam/io/camera.h"
#include "hdrslam/radiometry/response.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/slam/frame.h"

namespace hdrslam {

struct StreamFrame {
  RgbdInput input;
  std::optional<Eigen::Isometry3d> groundtruth;  // world_from_camera from groundtruth.txt, when known
  std::string name;                              // the frame's file(s), for messages
};

class RgbdStream {
 public:
  virtual ~RgbdStream() = default;
  virtual std::string description() const = 0;
  virtual const CameraInfo& camera() const = 0;
  virtual int size() const = 0;                 // number of frames
  virtual bool has_exposures() const = 0;
  // Frame `index` in [0, size()). Throws hdrslam::Error naming the file for unreadable data; a frame that reads
  // but cannot be used (no depth file, colour and depth of different sizes) is returned with `problem` set.
  virtual StreamFrame Read(int index, std::string* problem) const = 0;
  // Every file and directory the stream reads (the sequence directory, its index files and images, a .klg): what
  // an output must not replace (util/output_paths.h).
  virtual std::vector<std::filesystem::path> files() const = 0;
};

struct StreamOptions {
  std::optional<std::string> camera_preset;        // "fr1" | "fr2" | "fr3": TUM intrinsics without camera.yaml
  std::optional<std::filesystem::path> camera_yaml;  // overrides the sequence's camera.yaml
  bool Check() const;
};

// A sequence directory (rgb.txt, depth.txt, optional exposure.txt, groundtruth.txt, camera.yaml) or a .klg file.
// Throws hdrslam::Error naming the file and line of anything malformed.
std::unique_ptr<RgbdStream> OpenRgbdStream(const std::filesystem::path& path, const StreamOptions& options = {});

// The radiometric calibration a stream is rectified with: the CRF and vignetting files given (overrides), else
// those camera.yaml names, else the sRGB curve and no vignetting (with a warning: radiance is then approximate).
struct StreamCalibration {
  InverseResponse crf;
  VignettingMap vignetting;  // empty = none
  std::string crf_source, vignetting_source;  // file names, or "sRGB (assumed)" / "none"
};
// Without a CRF file: the warning logged and the name reported (a tool whose flags or report say it otherwise).
struct SrgbFallback {
  std::string warning = "no CRF given (--crf or camera.yaml 'crf'): assuming the sRGB curve; radiance is approximate";
  std::string source = "sRGB (assumed)";
};
StreamCalibration LoadStreamCalibration(const CameraInfo& camera,
                                        const std::optional<std::filesystem::path>& crf_file = std::nullopt,
                                        const std::optional<std::filesystem::path>& vignetting_file = std::nullopt,
                                        const SrgbFallback& srgb = {});

}  // namespace hdrslam
