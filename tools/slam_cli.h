// The flags of the SLAM pipeline, shared by hdrslam-reconstruct and hdrslam-capture's map controller.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "hdrslam/slam/pipeline.h"

namespace hdrslam {

struct SlamCli {
  SlamOptions options;
  std::string colour = "hdr";
  std::vector<int> iterations = [] {
    const TrackingOptions defaults;
    return std::vector<int>(defaults.iterations.begin(), defaults.iterations.end());
  }();
  bool no_photometric = false;
  std::optional<std::filesystem::path> crf, vignetting;  // override camera.yaml
};

// Tracking, fusion, prediction and map-controller flags (--color, --crf, --iterations, --icp-weight, ...).
void AddSlamOptions(CLI::App& app, SlamCli& cli);
// The map controller's flags alone (--control-step, --control-sigma, ...), for hdrslam-capture --controller map.
void AddMapControlOptions(CLI::App& app, SlamCli& cli);
// The options with the colour mode and iteration schedule applied, validated.
SlamOptions FinishSlamOptions(const SlamCli& cli);

}  // namespace hdrslam
