#include "hdrslam/slam/rgbd_stream.h"

#include <fmt/format.h>

#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/klg.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace {

namespace fs = std::filesystem;

class SequenceStream : public RgbdStream {
 public:
  explicit SequenceStream(Sequence sequence) : sequence_(std::move(sequence)) {}
  std::string description() const override {
    return fmt::format("sequence {} ({} frames, {}x{}{})", sequence_.directory.string(), sequence_.frames.size(),
                       sequence_.camera.width, sequence_.camera.height,
                       sequence_.has_exposures ? "" : ", no exposure.txt");
  }
  const CameraInfo& camera() const override { return sequence_.camera; }
  int size() const override { return static_cast<int>(sequence_.frames.size()); }
  bool has_exposures() const override { return sequence_.has_exposures; }

  StreamFrame Read(int index, std::string* problem) const override {
    const SequenceFrame& f = sequence_.frames.at(static_cast<std::size_t>(index));
    StreamFrame frame;
    frame.name = f.rgb.filename().string();
    frame.groundtruth = f.world_from_camera;
    RgbdInput& input = frame.input;
    input.index = index;
    input.timestamp = f.timestamp;
    input.depth_scale = sequence_.camera.depth_scale;
    if (f.exposure) {
      input.exposure_ms = f.exposure->exposure_ms;
      input.gain = f.exposure->gain;
    }
    // Sizes are compared with the headers before any pixel is decoded (image_io.h, ReadImageOfSize).
    const cv::Size camera_size(sequence_.camera.width, sequence_.camera.height);
    cv::Size found;
    input.rgb = ReadRgb8OfSize(f.rgb, camera_size, &found);
    if (input.rgb.empty()) {
      *problem = fmt::format("{} is {}x{} but the camera is {}x{}", f.rgb.string(), found.width, found.height,
                             camera_size.width, camera_size.height);
      return frame;
    }
    if (!f.depth) {
      *problem = fmt::format("{}: no depth image within the association window", f.rgb.string());
      return frame;
    }
    input.depth = ReadImageOfSize(*f.depth, camera_size, &found);
    if (input.depth.empty()) {
      *problem = fmt::format("{} is {}x{} but {} is {}x{}", f.depth->string(), found.width, found.height,
                             f.rgb.string(), input.rgb.cols, input.rgb.rows);
      return frame;
    }
    if (input.depth.type() != CV_16UC1) {
      *problem = fmt::format("{}: depth must be a 16-bit single-channel image", f.depth->string());
      input.depth.release();
    }
    return frame;
  }

  std::vector<fs::path> files() const override {
    std::vector<fs::path> files = {sequence_.directory};
    for (const SequenceFrame& f : sequence_.frames) {  // index entries may name images outside the directory
      files.push_back(f.rgb);
      if (f.depth) files.push_back(*f.depth);
    }
    return files;
  }

 private:
  Sequence sequence_;
};

// An ElasticFusion log: no exposures, no poses, depth in millimetres. The reader is sequential; Read() seeks.
class KlgStream : public RgbdStream {
 public:
  KlgStream(const fs::path& path, const CameraInfo& camera) : camera_(camera) {
    KlgOptions options;
    options.width = camera.width;
    options.height = camera.height;
    reader_ = std::make_unique<KlgReader>(path, options);
    camera_.depth_scale = kKlgDepthScale;
  }
  std::string description() const override {
    return fmt::format("ElasticFusion log {} ({} frames, {}x{}, no exposures)", reader_->path().string(),
                       reader_->num_frames(), camera_.width, camera_.height);
  }
  const CameraInfo& camera() const override { return camera_; }
  int size() const override { return reader_->num_frames(); }
  bool has_exposures() const override { return false; }

  StreamFrame Read(int index, std::string* problem) const override {
    if (reader_->next_index() != index) reader_->Seek(index);
    KlgFrame klg;
    HDRSLAM_CHECK(reader_->Next(&klg), "{}: frame {} is past the end", reader_->path().string(), index);
    StreamFrame frame;
    frame.name = fmt::format("{} frame {}", reader_->path().filename().string(), index);
    frame.input.index = index;
    frame.input.timestamp = klg.timestamp_s;
    frame.input.rgb = klg.rgb;
    frame.input.depth = klg.depth;
    frame.input.depth_scale = kKlgDepthScale;
    if (klg.rgb.empty()) *problem = frame.name + ": no colour image";
    return frame;
  }
  std::vector<fs::path> files() const override { return {reader_->path()}; }

 private:
  CameraInfo camera_;
  std::unique_ptr<KlgReader> reader_;
};

// ElasticFusion's default intrinsics for logs (its -cal file absent): 640x480, f = 528, centre (320, 240).
CameraInfo ElasticFusionDefaultCamera() {
  CameraInfo camera;
  camera.fx = camera.fy = 528.0;
  camera.cx = 320.0;
  camera.cy = 240.0;
  camera.depth_scale = kKlgDepthScale;
  return camera;
}

}  // namespace

bool StreamOptions::Check() const {
  HDRSLAM_CHECK(!camera_preset || *camera_preset == "fr1" || *camera_preset == "fr2" || *camera_preset == "fr3",
                "StreamOptions.camera_preset = '{}' must be fr1, fr2 or fr3", camera_preset.value_or(""));
  return true;
}

std::unique_ptr<RgbdStream> OpenRgbdStream(const fs::path& path, const StreamOptions& options) {
  options.Check();
  CheckInputFileOrDirectory(path);
  if (fs::is_directory(path)) {
    SequenceReadOptions read;
    read.camera_preset = options.camera_preset;
    Sequence sequence = ReadSequence(path, read);
    if (options.camera_yaml) {
      const CameraInfo camera = ReadCameraYaml(*options.camera_yaml);
      sequence.camera = camera;
    }
    HDRSLAM_CHECK(!sequence.frames.empty(), "{}: the sequence has no frames", path.string());
    return std::make_unique<SequenceStream>(std::move(sequence));
  }
  if (path.extension() == ".klg") {
    CameraInfo camera = ElasticFusionDefaultCamera();
    if (options.camera_yaml) {
      camera = ReadCameraYaml(*options.camera_yaml);
    } else if (options.camera_preset) {
      camera = TumCameraPreset(*options.camera_preset);
    } else {
      spdlog::warn("{}: no --camera given; assuming ElasticFusion's default intrinsics (640x480, f = 528 px)",
                   path.string());
    }
    return std::make_unique<KlgStream>(path, camera);
  }
  ThrowFileError(path, "neither a sequence directory (rgb.txt, depth.txt, ...) nor an ElasticFusion .klg log");
}

StreamCalibration LoadStreamCalibration(const CameraInfo& camera, const std::optional<fs::path>& crf_file,
                                        const std::optional<fs::path>& vignetting_file, const SrgbFallback& srgb) {
  StreamCalibration calibration;
  const std::optional<fs::path> crf = crf_file ? crf_file : camera.crf;
  if (crf) {
    calibration.crf = ReadInverseResponse(*crf);
    calibration.crf_source = crf->string();
  } else {
    calibration.crf = InverseResponse::Srgb();
    calibration.crf_source = srgb.source;
    spdlog::warn("{}", srgb.warning);
  }
  const std::optional<fs::path> vignetting = vignetting_file ? vignetting_file : camera.vignetting;
  if (vignetting) {
    calibration.vignetting = ReadVignetting(*vignetting, cv::Size(camera.width, camera.height));
    calibration.vignetting_source = vignetting->string();
  } else {
    calibration.vignetting_source = "none";
  }
  return calibration;
}

}  // namespace hdrslam
