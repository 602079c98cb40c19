// The flags of hdrslam-capture's sources and controllers, shared by its record, stack and simulate modes.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "hdrslam/capture/controller.h"
#include "hdrslam/capture/sources.h"
#include "slam_cli.h"

namespace hdrslam {

struct CaptureCli {
  SyntheticSourceOptions synthetic;
  std::optional<std::filesystem::path> camera_yaml;  // intrinsics of the virtual camera
  std::string path_kind = "handheld";
  bool no_noise = false;
  std::vector<std::string> blackouts;  // --blackout START_S:DURATION_S, repeatable
  std::string whip_pan;                // --whip-pan START_S:DURATION_S
  std::string controller = "auto";
  FixedControllerOptions fixed;
  ScheduleControllerOptions schedule;
  AutoControllerOptions automatic;
  std::string metering = "mean";
  SlamCli map;  // --controller map: the SLAM pipeline run live
  std::optional<std::filesystem::path> map_crf, map_vignetting;
};

// "Synthetic source" flags: --response, --vignetting, --camera, --trajectory, --path, --duration, --fps, --seed,
// --motion-blur, --no-noise, exposure limits, and the perturbations --blackout, --whip-pan, --whip-angle.
void AddSyntheticOptions(CLI::App& app, CaptureCli& cli);
// "Exposure control" flags: --controller, --exposure, --gain, --target, --metering, --damping.
void AddControllerOptions(CLI::App& app, CaptureCli& cli);
// The synthetic options with the camera file, path kind and noise switch applied (validated).
SyntheticSourceOptions FinishSyntheticOptions(const CaptureCli& cli);
// The controller --controller names; map: MakeMapControllerForSource with `synthetic`, the options the source was
// opened with.
std::unique_ptr<ExposureController> MakeController(const CaptureCli& cli, const FrameSource& source,
                                                   const SyntheticSourceOptions& synthetic);

}  // namespace hdrslam
