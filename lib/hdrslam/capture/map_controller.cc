#include "hdrslam/capture/map_controller.h"

#include <spdlog/spdlog.h>

#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/slam/rgbd_stream.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

class MapController : public ExposureController {
 public:
  explicit MapController(const MapControllerOptions& options) : options_(options) { options_.Check(); }
  std::string name() const override { return "map"; }

  ExposureRequest Initial(const SourceInfo& source) override {
    HDRSLAM_CHECK(source.has_depth, "controller map: the source ({}) has no depth; the map controller needs RGB-D",
                  source.description);
    slam_ = std::make_unique<DenseSlam>(source.camera, options_.crf, options_.vignetting, options_.slam);
    return {slam_->next_exposure_ms(), options_.gain};
  }

  ExposureRequest Next(const CapturedFrame& frame, const SourceInfo& source) override {
    RgbdInput input;
    input.index = frame_index_++;
    input.timestamp = frame.timestamp;
    input.rgb = frame.rgb;
    input.depth = frame.depth;
    input.depth_scale = source.camera.depth_scale;
    input.exposure_ms = frame.exposure_ms;  // what the camera used, not what was asked for
    input.gain = frame.gain;
    const FrameReport report = slam_->ProcessFrame(input);
    spdlog::debug("map controller: {}", report.BriefReport());
    return {slam_->next_exposure_ms(), options_.gain};
  }

 private:
  MapControllerOptions options_;
  std::unique_ptr<DenseSlam> slam_;
  int frame_index_ = 0;
};

}  // namespace

bool MapControllerOptions::Check() const {
  slam.Check();
  HDRSLAM_CHECK_OPTION_GT(MapControllerOptions, gain, 0);
  return true;
}

std::unique_ptr<ExposureController> MakeMapController(const MapControllerOptions& options) {
  return std::make_unique<MapController>(options);
}

MapControllerOptions MapControllerOptionsForSource(MapControllerOptions options, const FrameSource& source,
                                                   const MapCalibrationFiles& files,
                                                   const SyntheticSourceOptions& synthetic) {
  const CameraInfo& camera = source.info().camera;
  if (!source.info().synthetic) {
    const StreamCalibration calibration = LoadStreamCalibration(camera, files.crf, files.vignetting);
    options.crf = calibration.crf;
    options.vignetting = calibration.vignetting;
  } else {
    options.crf = files.crf ? ReadInverseResponse(*files.crf)
                            : LoadSensorResponse(synthetic.response).ToInverseResponse();
    options.vignetting = files.vignetting ? ReadVignetting(*files.vignetting, cv::Size(camera.width, camera.height))
                                          : LoadSensorVignetting(synthetic.vignetting, camera.width, camera.height);
  }
  // Fail before a recorder creates the directory: a colour-only source, or a camera the pipeline cannot take.
  HDRSLAM_CHECK(source.info().has_depth, "--controller map needs an RGB-D source; {} has no depth",
                source.info().description);
  DenseSlam::CheckInputs(camera, options.vignetting, options.slam);
  return options;
}

std::unique_ptr<ExposureController> MakeMapControllerForSource(const MapControllerOptions& options,
                                                               const FrameSource& source,
                                                               const MapCalibrationFiles& files,
                                                               const SyntheticSourceOptions& synthetic) {
  return MakeMapController(MapControllerOptionsForSource(options, source, files, synthetic));
}

}  // namespace hdrslam
