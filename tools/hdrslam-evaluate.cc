// hdrslam-evaluate: trajectories (ATE, RPE), surfel models against the simulator's truth, and calibrations
// against truth files or (exposure stacks) against themselves; a table, --json and --plot (docs/evaluate.md).
#include <nlohmann/json.hpp>

#include "evaluate_cli.h"
#include "evaluate_mesh_cli.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/output_paths.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  namespace fs = std::filesystem;
  CLI::App app{"Evaluate hdrslam's outputs against ground truth (docs/evaluate.md). Every subcommand prints a table "
               "(stdout), writes --json FILE ('-': stdout, the table then goes to stderr) and --plot DIR (PNG)."};
  ToolContext context;
  AddCommonOptions(app, context);
  app.require_subcommand(1);
  EvaluateCli cli;
  AddEvaluateCommands(app, cli);
  AddEvaluateMeshCommand(app, cli);
  const fs::path &first = cli.first, &second = cli.second;

  auto check_options = [&] {
    cli.trajectory.Check();
    cli.model_options.Check();
    cli.seen_options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    // The outputs are checked before any work: none may be an input; an existing one needs --overwrite.
    const ColourInputs& given = cli.colour;
    std::vector<fs::path> inputs = {first,       second,          fs::path(given.truth), given.sequence,
                                    given.poses, given.camera_yaml, cli.stack_crf,        cli.stack_vignetting};
    if (cli.stack->parsed())
      for (const StackImage& image : ReadExposureStack(first).images) inputs.push_back(image.path);
    if (!cli.json.empty() && cli.json != "-") {
      CheckOutputPath(cli.json);  // first: a device or FIFO is named as such, with or without --overwrite
      CheckNotAnInput(cli.json, inputs, OutputKind::kFile);
      CheckOverwrite(cli.json, cli.overwrite);
    }
    EvaluationReport report;
    if (cli.ate->parsed()) {
      const TrajectoryEvaluation t = EvaluateTrajectoryFiles(first, second, cli.trajectory);
      report = AteReport(t.metrics, t.estimate, t.truth, cli.trajectory);
    } else if (cli.rpe->parsed()) {
      std::vector<RpeDelta> deltas;
      for (const std::string& text : cli.deltas) deltas.push_back(ParseRpeDelta(text));
      report = RpeReport(EvaluateRpeFiles(first, second, deltas, cli.trajectory).deltas, cli.trajectory);
    } else if (cli.colour_command->parsed()) {
      if (given.truth.empty() && given.sequence.empty())
        throw CLI::RequiredError("--truth (or --sequence with a truth/)");
      ColourInputs colour = ColourInputsFromSequence(given);
      colour.model = first;
      if (!colour.poses.empty() && colour.camera_yaml.empty()) throw CLI::RequiredError("--camera (with --poses)");
      report = ColourReport(EvaluateColourFiles(colour, cli.model_options, cli.seen_options));
      report.json["model"] = first.string();
    } else if (cli.mesh->parsed()) {
      report = EvaluateMeshCommand(cli);
    } else if (cli.crf->parsed()) {
      const CrfEvaluation crf = EvaluateCrfFiles(first, second);
      report = CrfReport(crf.error, crf.candidate, crf.truth, second.filename().string());
    } else if (cli.vignetting->parsed()) {
      report = VignettingReport(EvaluateVignettingFiles(first, second));
    } else {
      const StackConsistencyResult result = ExposureStackConsistencyFiles(first, cli.stack_crf, cli.stack_vignetting);
      if (result.pixels == 0)
        ThrowFileError(first, fmt::format("no pixel is valid in both images of any of the {} neighbouring exposure "
                                          "pairs: nothing to compare",
                                          result.pairs.size()));
      report = StackReport(result);
    }
    report.json["inputs"] = nlohmann::json::array();
    for (const fs::path& input : {first, second})
      if (!input.empty()) report.json["inputs"].push_back(input.string());
    WriteEvaluationReport(report, cli.json, cli.plots, cli.overwrite, inputs);
    return 0;
  });
}
