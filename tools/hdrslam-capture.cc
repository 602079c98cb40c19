// hdrslam-capture: records sequences (a source + an exposure controller), calibration stacks ('stack'), and the
// simulator's other outputs ('simulate'): calibration captures, bracketed directories, scene files, radiance
// ground truth at 3D points.
#include <spdlog/spdlog.h>

#include "capture_commands_cli.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  namespace fs = std::filesystem;
  CLI::App app{"Record an RGB-D sequence directory (docs/formats.md) from SOURCE, each frame's exposure chosen by "
               "the controller:\n  hdrslam-capture --source SOURCE --controller fixed|schedule|auto|map -o SEQDIR\n"
               "(map: the paper's controller, the SLAM pipeline run live)\nSOURCE: "
               "synthetic[:SCENE] (a built-in scene: office, cavity, flat-wall, or a scene YAML; with ground truth), "
               "bracketed:DIR, openni2[:URI], opencv:INDEX. 'stack' records calibration captures, 'simulate' writes "
               "the simulator's other outputs. Ctrl-C ends a recording after the current frame; what was written "
               "stays a valid sequence."};
  ToolContext context;
  AddCommonOptions(app, context);
  CaptureCli cli;
  std::string source_spec;
  fs::path output;
  RecordOptions record;
  app.add_option("--source", source_spec, "Camera source (see above)");
  app.add_option("-o,--output", output, "Output sequence directory (created; must not hold a recording)");
  app.add_option("--frames", record.max_frames, "Stop after this many frames (0 = the source's end)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  AddControllerOptions(app, cli);
  AddSyntheticOptions(app, cli);
  app.require_subcommand(0, 1);

  StackCli stack;
  AddStackCommand(app, stack, output);
  SimulateCli simulate;
  AddSimulateCommands(app, simulate, output);

  auto check_options = [&] {  // every mode's options; those of the modes not run keep their (valid) defaults
    simulate.crf.Check();
    simulate.flat.Check();
    simulate.brackets.Check();
    stack.options.Check();
    record.Check();
    cli.fixed.Check();
    cli.schedule.Check();
    cli.automatic.Check();
    FinishSlamOptions(cli.map);
  };
  return RunTool(app, context, argc, argv, check_options, [&]() -> int {
    if (simulate.command->parsed()) return RunSimulate(simulate, cli, app.count("--texel") > 0, output);
    SyntheticSourceOptions synthetic = FinishSyntheticOptions(cli);
    if (source_spec.empty()) throw CLI::RequiredError("--source");
    if (!stack.command->parsed() && output.empty()) throw CLI::RequiredError("--output");
    if (stack.command->parsed()) {
      stack.options.kind = stack.kind == "crf" ? StackKind::kCrf : StackKind::kFlatField;
      if (stack.options.kind == StackKind::kCrf) synthetic.path.kind = PathKind::kStatic;  // a static camera
      synthetic.path.duration_s = stack.options.DurationS(synthetic.frame_rate_hz);
    }
    std::unique_ptr<FrameSource> source = OpenSource(source_spec, synthetic);
    spdlog::info("source: {}", source->info().description);
    RecordResult result;
    if (stack.command->parsed()) {
      stack.options.stop = InstallInterruptFlag();
      result = RecordStack(*source, output, stack.options);
    } else {
      record.stop = InstallInterruptFlag();
      result = RecordSequence(*source, *MakeController(cli, *source, synthetic), output, record);
    }
    if (result.interrupted) spdlog::warn("interrupted: {} recorded {} frames, a valid sequence", output.string(),
                                         result.frames);
    return 0;
  });
}
