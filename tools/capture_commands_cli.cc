#include "capture_commands_cli.h"

#include <tuple>

#include <spdlog/spdlog.h>

#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/radiance_query.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "tool_common.h"

namespace hdrslam {

void AddStackCommand(CLI::App& app, StackCli& stack, std::filesystem::path& output) {
  CLI::App* command = stack.command = app.add_subcommand(
      "stack", "Record a calibration capture from --source with a static camera: an exposure sweep (crf) or "
               "flat-field frames at one exposure");
  StackCaptureOptions& options = stack.options;
  command->add_option("--kind", stack.kind,
                      "crf (for hdrslam-calibrate-crf) or flat-field (hdrslam-calibrate-vignetting)")
      ->capture_default_str()->check(CLI::IsMember({"crf", "flat-field"}));
  command->add_option("--min-exposure", options.min_exposure_ms, "crf: shortest exposure of the sweep, ms")
      ->capture_default_str();
  command->add_option("--max-exposure", options.max_exposure_ms, "crf: longest exposure of the sweep, ms")
      ->capture_default_str();
  command->add_option("--steps", options.steps, "crf: exposure steps (geometric)")->capture_default_str();
  command->add_option("--frames-per-step", options.frames_per_step,
                      "Frames recorded per step (crf) / in all (flat-field)")->capture_default_str();
  command->add_option("--settle", options.settle_frames, "Frames dropped after each exposure change")
      ->capture_default_str();
  command->add_option("--flat-target", options.flat_target_level,
                      "flat-field: level the brightest 1% of the frame is exposed to")->capture_default_str();
  command->add_option("-o,--output", output, "Output directory")->required();
}

void AddSimulateCommands(CLI::App& app, SimulateCli& s, std::filesystem::path& output) {
  s.command = app.add_subcommand("simulate", "Write a synthetic capture with its ground truth");
  s.command->require_subcommand(1);
  s.flat.width = 640;
  s.flat.height = 480;
  s.crf_stack = s.command->add_subcommand(
      "crf-stack", "Exposure stack of a flat synthetic target: stack_NN.png, stack.txt (list file), crf_true.txt");
  s.flat_field = s.command->add_subcommand(
      "flat-field", "Flat-field frames under a moving lighting gradient: flat_NN.png, flat.txt, true_vignetting.exr, "
                    "crf.txt");
  for (auto [command, width, height] : {std::tuple{s.crf_stack, &s.crf.width, &s.crf.height},
                                        std::tuple{s.flat_field, &s.flat.width, &s.flat.height}}) {
    command->add_option("--width", *width, "Image width, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
    command->add_option("--height", *height, "Image height, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
  }
  s.crf_stack->add_option("--exposures", s.crf.num_exposures, "Number of exposures, geometric from min to max")
      ->capture_default_str()->check(CLI::Range(3, 1000));
  s.crf_stack->add_option("--min-exposure", s.crf.min_exposure_ms, "Shortest exposure, ms")->capture_default_str();
  s.crf_stack->add_option("--max-exposure", s.crf.max_exposure_ms, "Longest exposure, ms")->capture_default_str();
  s.crf_stack->add_option("--mid-electrons", s.crf.mid_grey_electrons, "Electrons collected at level 128 (shot noise)")
      ->capture_default_str();
  s.crf_stack->add_option("--read-noise", s.crf.read_noise_electrons, "Read noise, electrons")->capture_default_str();
  s.flat_field->add_option("--frames", s.flat.num_frames, "Number of frames")->capture_default_str()->check(
      CLI::Range(3, 10000));
  s.flat_field->add_option("--min-gradient", s.flat.min_gradient,
                           "Smallest lighting gradient across the image (relative)")->capture_default_str();
  s.flat_field->add_option("--max-gradient", s.flat.max_gradient,
                           "Largest lighting gradient across the image (relative)")->capture_default_str();
  s.bracketed = s.command->add_subcommand(
      "bracketed", "Bracketed directory: every pose of the path at each of --exposures, with depth and ground truth");
  s.bracketed->add_option("--scene", s.scene, "Built-in scene or scene YAML")->capture_default_str();
  s.bracketed->add_option("--exposures", s.brackets.exposures_ms, "Exposures of every pose, ms")->capture_default_str();
  s.bracketed->add_option("--rate", s.brackets.frame_rate_hz, "Poses per second of the path")->capture_default_str();
  s.bracketed->add_option("--max-poses", s.brackets.max_frames, "At most this many poses (0 = the whole path)");
  s.scene_file = s.command->add_subcommand("scene", "Write a built-in scene as a scene YAML to edit");
  s.scene_file->add_option("name", s.scene, "Built-in scene")->required();
  s.radiance = s.command->add_subcommand(
      "radiance", "Ground-truth radiance at 3D points: reads 'x y z' lines, writes 'x y z R G B' (nan: no surface)");
  s.radiance->add_option("--scene", s.scene, "Built-in scene or scene YAML (e.g. SEQDIR/truth/scene.yaml)")
      ->capture_default_str();
  s.radiance->add_option("points", s.points, "Text file of world points, metres")->required()
      ->check(CLI::ExistingFile);
  s.radiance->add_option("--tolerance", s.tolerance_m, "Largest distance to a surface, metres")
      ->capture_default_str()->check(CLI::PositiveNumber);
  for (CLI::App* command : {s.crf_stack, s.flat_field, s.bracketed})
    command->add_option("-o,--output", output, "Output directory")->required();
  for (CLI::App* command : {s.scene_file, s.radiance})
    command->add_option("-o,--output", output, "Output file")->required();
}

int RunSimulate(const SimulateCli& s, const CaptureCli& cli, bool texel_given, const std::filesystem::path& output) {
  const std::string response = cli.synthetic.response;
  if (s.crf_stack->parsed() || s.flat_field->parsed()) {
    if (std::filesystem::exists(response))
      throw CLI::ValidationError("--response", "simulate crf-stack and flat-field take a built-in curve; for a CRF "
                                               "file record with 'stack --source synthetic:...'");
    const CameraResponseModel model = BuiltinResponseModel(response);
    StackSimulationOptions crf = s.crf;
    FlatFieldSimulationOptions flat = s.flat;
    crf.seed = flat.seed = cli.synthetic.camera.seed;
    s.crf_stack->parsed() ? crf.Check() : flat.Check();  // before anything is created
    PrepareOutputDirectory(output);
    if (s.crf_stack->parsed()) {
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
  if (s.scene_file->parsed()) {
    WriteSceneYaml(output, BuiltinScene(s.scene));
    return 0;
  }
  if (s.radiance->parsed()) {
    // A recording's truth/scene.yaml: bake the lighting as the recording did (truth.json), unless --texel says.
    SceneOptions scene_options = cli.synthetic.scene_options;
    if (!texel_given) scene_options.cache_texel_m = RecordedTexel(std::filesystem::path(s.scene).parent_path(), scene_options.cache_texel_m);
    const std::vector<Eigen::Vector3d> query = ReadPointList(s.points);
    WriteRadianceQuery(output, Scene(LoadScene(s.scene), scene_options), query, s.tolerance_m);
    return 0;
  }
  SyntheticSourceOptions synthetic = FinishSyntheticOptions(cli);
  synthetic.scene = s.scene;
  s.brackets.Check();
  const auto camera = MakeVirtualCamera(synthetic);  // every input checked before the directory is made
  const int poses = WriteSimulatedBracketed(*camera, response, s.brackets, output);
  spdlog::info("wrote {} poses x {} exposures into {}", poses, s.brackets.exposures_ms.size(), output.string());
  return 0;
}

}  // namespace hdrslam
