// hdrslam-capture's subcommands besides recording: 'stack' (calibration captures from a source) and 'simulate'
// (the simulator's other outputs), their flags and the simulate mode's one library call per output.
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "capture_cli.h"
#include "hdrslam/capture/recorder.h"
#include "hdrslam/sim/calibration_stack.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/sim/simulated_outputs.h"

namespace hdrslam {

struct StackCli {
  CLI::App* command = nullptr;
  StackCaptureOptions options;
  std::string kind = "crf";  // crf | flat-field
};

struct SimulateCli {
  CLI::App *command = nullptr, *crf_stack = nullptr, *flat_field = nullptr, *bracketed = nullptr, *scene_file = nullptr,
           *radiance = nullptr;
  StackSimulationOptions crf;
  FlatFieldSimulationOptions flat;
  BracketedSimulationOptions brackets;
  std::string scene = "office";
  std::filesystem::path points;  // radiance: the query points
  double tolerance_m = 0.01;
};

// 'stack' and its flags; -o goes to `output`.
void AddStackCommand(CLI::App& app, StackCli& stack, std::filesystem::path& output);
// 'simulate' and its five subcommands with their flags; -o goes to `output`.
void AddSimulateCommands(CLI::App& app, SimulateCli& simulate, std::filesystem::path& output);
// Runs the simulate subcommand that was parsed; `texel_given`: --texel was on the command line.
int RunSimulate(const SimulateCli& simulate, const CaptureCli& cli, bool texel_given,
                const std::filesystem::path& output);

}  // namespace hdrslam
