// hdrslam-reconstruct's flags for fusion at given poses (--poses) and loop closure (--loop-closure, the pose
// graph and verification thresholds).
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "hdrslam/slam/reconstruction.h"

namespace hdrslam {

struct LoopCli {
  std::string loop_closure = "on";
};

void AddLoopClosureOptions(CLI::App& app, LoopCli& cli, ReconstructionOptions& options);
// --loop-closure applied (off with --poses: the poses are taken as they are).
void FinishLoopClosureOptions(const LoopCli& cli, ReconstructionOptions& options);

}  // namespace hdrslam
