// hdrslam-capture: records sequences (a source + an exposure controller), calibration stacks ('stack'), and the
// simulator's other outputs ('simulate'): calibration captures, bracketed directories, scene files, radiance
// ground truth at 3D points.
#include <spdlog/spdlog.h>

#include "capture_cli.h"
#include "hdrslam/capture/recorder.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/calibration_stack.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/sim/radiance_query.h"
#include "hdrslam/sim/simulated_outputs.h"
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

  CLI::App* stack = app.add_subcommand("stack", "Record a calibration capture from --source with a static camera: "
                                                "an exposure sweep (crf) or flat-field frames at one exposure");
  StackCaptureOptions stack_options;
  std::string stack_kind = "crf";
  stack->add_option("--kind", stack_kind, "crf (for hdrslam-calibrate-crf) or flat-field (hdrslam-calibrate-vignetting)")
      ->capture_default_str()->check(CLI::IsMember({"crf", "flat-field"}));
  stack->add_option("--min-exposure", stack_options.min_exposure_ms, "crf: shortest exposure of the sweep, ms")
      ->capture_default_str();
  stack->add_option("--max-exposure", stack_options.max_exposure_ms, "crf: longest exposure of the sweep, ms")
      ->capture_default_str();
  stack->add_option("--steps", stack_options.steps, "crf: exposure steps (geometric)")->capture_default_str();
  stack->add_option("--frames-per-step", stack_options.frames_per_step,
                    "Frames recorded per step (crf) / in all (flat-field)")->capture_default_str();
  stack->add_option("--settle", stack_options.settle_frames, "Frames dropped after each exposure change")
      ->capture_default_str();
  stack->add_option("--flat-target", stack_options.flat_target_level,
                    "flat-field: level the brightest 1% of the frame is exposed to")->capture_default_str();

  CLI::App* simulate = app.add_subcommand("simulate", "Write a synthetic capture with its ground truth");
  simulate->require_subcommand(1);
  StackSimulationOptions crf;
  FlatFieldSimulationOptions flat;
  flat.width = 640;
  flat.height = 480;
  CLI::App* crf_stack = simulate->add_subcommand(
      "crf-stack", "Exposure stack of a flat synthetic target: stack_NN.png, stack.txt (list file), crf_true.txt");
  CLI::App* flat_field = simulate->add_subcommand(
      "flat-field", "Flat-field frames under a moving lighting gradient: flat_NN.png, flat.txt, true_vignetting.exr, "
                    "crf.txt");
  for (auto [command, width, height] : {std::tuple{crf_stack, &crf.width, &crf.height},
                                        std::tuple{flat_field, &flat.width, &flat.height}}) {
    command->add_option("--width", *width, "Image width, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
    command->add_option("--height", *height, "Image height, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
  }
  crf_stack->add_option("--exposures", crf.num_exposures, "Number of exposures, geometric from min to max")
      ->capture_default_str()->check(CLI::Range(3, 1000));
  crf_stack->add_option("--min-exposure", crf.min_exposure_ms, "Shortest exposure, ms")->capture_default_str();
  crf_stack->add_option("--max-exposure", crf.max_exposure_ms, "Longest exposure, ms")->capture_default_str();
  crf_stack->add_option("--mid-electrons", crf.mid_grey_electrons, "Electrons collected at level 128 (shot noise)")
      ->capture_default_str();
  crf_stack->add_option("--read-noise", crf.read_noise_electrons, "Read noise, electrons")->capture_default_str();
  flat_field->add_option("--frames", flat.num_frames, "Number of frames")->capture_default_str()->check(
      CLI::Range(3, 10000));
  flat_field->add_option("--min-gradient", flat.min_gradient, "Smallest lighting gradient across the image (relative)")
      ->capture_default_str();
  flat_field->add_option("--max-gradient", flat.max_gradient, "Largest lighting gradient across the image (relative)")
      ->capture_default_str();

  std::string scene = "office";
  CLI::App* bracketed = simulate->add_subcommand(
      "bracketed", "Bracketed directory: every pose of the path at each of --exposures, with depth and ground truth");
  BracketedSimulationOptions brackets;
  bracketed->add_option("--scene", scene, "Built-in scene or scene YAML")->capture_default_str();
  bracketed->add_option("--exposures", brackets.exposures_ms, "Exposures of every pose, ms")->capture_default_str();
  bracketed->add_option("--rate", brackets.frame_rate_hz, "Poses per second of the path")->capture_default_str();
  bracketed->add_option("--max-poses", brackets.max_frames, "At most this many poses (0 = the whole path)");
  CLI::App* scene_file = simulate->add_subcommand("scene", "Write a built-in scene as a scene YAML to edit");
  scene_file->add_option("name", scene, "Built-in scene")->required();
  CLI::App* radiance = simulate->add_subcommand(
      "radiance", "Ground-truth radiance at 3D points: reads 'x y z' lines, writes 'x y z R G B' (nan: no surface)");
  fs::path points;
  double tolerance_m = 0.01;
  radiance->add_option("--scene", scene, "Built-in scene or scene YAML (e.g. SEQDIR/truth/scene.yaml)")
      ->capture_default_str();
  radiance->add_option("points", points, "Text file of world points, metres")->required()->check(CLI::ExistingFile);
  radiance->add_option("--tolerance", tolerance_m, "Largest distance to a surface, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  for (CLI::App* command : {stack, crf_stack, flat_field, bracketed})
    command->add_option("-o,--output", output, "Output directory")->required();
  for (CLI::App* command : {scene_file, radiance}) command->add_option("-o,--output", output, "Output file")->required();

  auto check_options = [&] {  // every mode's options; those of the modes not run keep their (valid) defaults
    crf.Check();
    flat.Check();
    brackets.Check();
    stack_options.Check();
    record.Check();
    cli.fixed.Check();
    cli.schedule.Check();
    cli.automatic.Check();
    FinishSlamOptions(cli.map);
  };
  return RunTool(app, context, argc, argv, check_options, [&]() -> int {
    const std::string response = cli.synthetic.response;
    if (crf_stack->parsed() || flat_field->parsed()) {
      if (std::filesystem::exists(response))
        throw CLI::ValidationError("--response", "simulate crf-stack and flat-field take a built-in curve; for a CRF "
                                                 "file record with 'stack --source synthetic:...'");
      const CameraResponseModel model = BuiltinResponseModel(response);
      crf.seed = flat.seed = cli.synthetic.camera.seed;
      crf_stack->parsed() ? crf.Check() : flat.Check();  // before anything is created
      PrepareOutputDirectory(output);
      if (crf_stack->parsed()) {
        const auto list = WriteSimulatedStack(SimulateExposureStack(model, crf), output);
        WriteInverseResponse(output / "crf_true.txt", model.ToInverseResponse(),
                             {"ground truth of hdrslam-capture simulate crf-stack --response " + response});
        spdlog::info("wrote {} images {}x{} and {}", crf.num_exposures, crf.width, crf.height, list.string());
      } else {
        const auto list = WriteSimulatedFlatField(SimulateFlatField(model, flat), model, output);
        spdlog::info("wrote {} flat-field frames {}x{} and {}", flat.num_frames, flat.width, flat.height, list.string());
      }
      return 0;
    }
    if (scene_file->parsed()) {
      WriteSceneYaml(output, BuiltinScene(scene));
      return 0;
    }
    if (radiance->parsed()) {
      // A recording's truth/scene.yaml: bake the lighting as the recording did (truth.json), unless --texel says.
      SceneOptions scene_options = cli.synthetic.scene_options;
      if (app.count("--texel") == 0)
        scene_options.cache_texel_m = RecordedTexel(fs::path(scene).parent_path(), scene_options.cache_texel_m);
      const std::vector<Eigen::Vector3d> query = ReadPointList(points);
      WriteRadianceQuery(output, Scene(LoadScene(scene), scene_options), query, tolerance_m);
      return 0;
    }
    SyntheticSourceOptions synthetic = FinishSyntheticOptions(cli);
    if (bracketed->parsed()) {
      synthetic.scene = scene;
      brackets.Check();
      const auto camera = MakeVirtualCamera(synthetic);  // every input checked before the directory is made
      const int poses = WriteSimulatedBracketed(*camera, response, brackets, output);
      spdlog::info("wrote {} poses x {} exposures into {}", poses, brackets.exposures_ms.size(), output.string());
      return 0;
    }
    if (source_spec.empty()) throw CLI::RequiredError("--source");
    if (!stack->parsed() && output.empty()) throw CLI::RequiredError("--output");
    if (stack->parsed() && stack_kind == "crf") {
      // A static camera, long enough for the whole sweep (settling frames included).
      synthetic.path.kind = PathKind::kStatic;
      const int frames = stack_options.steps * (stack_options.settle_frames + stack_options.frames_per_step);
      synthetic.path.duration_s = (frames + 1) / synthetic.frame_rate_hz;
    } else if (stack->parsed()) {
      synthetic.path.duration_s = (16 * (stack_options.settle_frames + 1) + stack_options.frames_per_step) /
                                  synthetic.frame_rate_hz;  // exposure search, then the frames
    }
    std::unique_ptr<FrameSource> source = OpenSource(source_spec, synthetic);
    spdlog::info("source: {}", source->info().description);
    RecordResult result;
    if (stack->parsed()) {
      stack_options.kind = stack_kind == "crf" ? StackKind::kCrf : StackKind::kFlatField;
      stack_options.stop = InstallInterruptFlag();
      result = RecordStack(*source, output, stack_options);
    } else {
      record.stop = InstallInterruptFlag();
      result = RecordSequence(*source, *MakeController(cli, *source, source_spec, synthetic), output, record);
    }
    if (result.interrupted) spdlog::warn("interrupted: {} recorded {} frames, a valid sequence", output.string(),
                                         result.frames);
    return 0;
  });
}
