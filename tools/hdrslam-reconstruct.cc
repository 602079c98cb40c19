// hdrslam-reconstruct: an RGB-D sequence -> an HDR surfel model (model.ply), its trajectory and a report.
#include <spdlog/spdlog.h>

#include "hdrslam/slam/reconstruction.h"
#include "hdrslam/util/interrupt.h"
#include "loop_cli.h"
#include "slam_cli.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  namespace fs = std::filesystem;
  CLI::App app{"Reconstruct SEQDIR as a surfel model with high dynamic range colour (Alexandrov et al. 2017):\n"
               "  hdrslam-reconstruct SEQDIR -o OUTDIR [--color hdr|ldr] [--world first|groundtruth] [--poses TUM.txt]\n"
               "SEQDIR: a sequence directory (docs/formats.md; TUM RGB-D sequences read as-is with --camera fr1|fr2|fr3) "
               "or an ElasticFusion .klg log. Without exposure.txt the exposure of every frame is estimated against "
               "the model. OUTDIR receives model.ply (surfels, docs/formats.md), trajectory.txt (TUM, camera-to-world) "
               "and report.json (with the loop candidates); with loop closure (on by default) the trajectory is the "
               "optimised one and the model is re-fused at it; it is written as OUTDIR.partial/ and renamed when complete. Ctrl-C stops after the "
               "current frame and still writes the outputs of the frames done (partial: exit status 130 for "
               "SIGINT, 143 for SIGTERM)."};
  ToolContext context;
  AddCommonOptions(app, context);
  fs::path input, output;
  std::string world = "first", camera;
  ReconstructionOptions options;
  SlamCli slam;
  LoopCli loops;
  app.add_option("SEQDIR", input, "Sequence directory or .klg file")->required();
  app.add_option("-o,--output", output,
                 "Output directory (refused if it exists, unless --overwrite; never one that is or holds an input)")
      ->required();
  app.add_option("--world", world,
                 "World frame: first (the first camera's) or groundtruth (the first frame at its groundtruth.txt pose, "
                 "so the model lies in the ground truth's frame)")
      ->capture_default_str()->check(CLI::IsMember({"first", "groundtruth"}));
  app.add_option("--camera", camera, "Intrinsics when the input has no camera.yaml: fr1, fr2, fr3 (TUM) or a camera.yaml");
  app.add_flag("--overwrite", options.overwrite,
               "Replace an existing OUTDIR (only once the new one is complete; never an input, nor a directory holding "
               "one)");
  app.add_flag("--all", options.all_surfels, "Write every surfel, not only the stable ones (weight >= --stable-weight)");
  app.add_flag("--predictions", options.write_predictions,
               "Also write OUTDIR/predictions/: per-frame predicted saturation (eq. 5) and radiance maps (EXR)");
  app.add_flag("--preload", options.preload, "Read all frames before processing (timings without disk reads)");
  app.add_option("--max-frames", options.max_frames, "Process at most this many frames (0 = all)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--max-lost-frames", options.max_lost_frames,
                 "Stop once tracking has been lost for this many consecutive frames (rejected or unusable, after "
                 "the first fused frame) and write the outputs of the frames done; 0 = never stop, keep "
                 "relocalising against the model at the last good pose")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  AddSlamOptions(app, slam);
  AddLoopClosureOptions(app, loops, options);

  auto check_options = [&] {
    options.slam = FinishSlamOptions(slam);
    options.world = WorldFrameFromString(world);
    FinishLoopClosureOptions(loops, options);
    options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    const ReconstructionSummary summary = RethrowNamingFile(input, [&] {
      return ReconstructSequence(input, StreamOptionsForCamera(camera), slam.crf, slam.vignetting, options, output,
                                 InstallInterruptFlag());
    });
    spdlog::info("{}", summary.BriefReport());
    spdlog::info("wrote {}", output.string());
    if (summary.stopped_lost) spdlog::warn("stopped early: tracking was lost ({})", output.string());
    if (summary.frames_fused == 0) spdlog::warn("no frame was fused: {} holds an empty model", output.string());
    if (summary.interrupted) {
      // Consistent for the frames done, but not the whole sequence: scripts and Slurm must see the interruption.
      const int signal_number = InterruptSignal();
      spdlog::warn("interrupted by {}: the outputs in {} are partial ({} frames processed); exit status {}",
                   SignalName(signal_number), output.string(), summary.frames, InterruptExitCode(signal_number));
      return InterruptExitCode(signal_number);
    }
    return 0;
  });
}
