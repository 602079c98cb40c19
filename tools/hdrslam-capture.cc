// hdrslam-capture: records data for the other tools. This version provides the simulator's calibration
// captures (`simulate crf-stack`, `simulate flat-field`); recording from cameras builds on it.
#include <spdlog/spdlog.h>

#include "hdrslam/io/calibration_files.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/calibration_stack.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/util/error.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  CLI::App app{"Record data for hdrslam. 'simulate' writes synthetic calibration captures with ground truth: an "
               "exposure stack of a static scene (for hdrslam-calibrate-crf) or flat-field frames (for "
               "hdrslam-calibrate-vignetting), seen through a built-in camera response with shot + read noise."};
  ToolContext context;
  AddCommonOptions(app, context);
  app.require_subcommand(1);
  CLI::App* simulate = app.add_subcommand("simulate", "Write a synthetic capture with its ground truth");
  simulate->require_subcommand(1);

  std::string response_name = "gamma-knee";
  std::filesystem::path output;
  StackSimulationOptions stack;
  FlatFieldSimulationOptions flat;
  flat.width = 640;
  flat.height = 480;
  auto add_common = [&](CLI::App* command, int& width, int& height, std::uint64_t& seed) {
    command->add_option("-o,--output", output, "Output directory (created; files inside are replaced)")->required();
    command->add_option("--response", response_name, "Built-in camera response")
        ->capture_default_str()->check(CLI::IsMember({"s-curve", "gamma-knee", "compressive", "srgb", "linear"}));
    command->add_option("--width", width, "Image width, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
    command->add_option("--height", height, "Image height, pixels")->capture_default_str()->check(CLI::Range(8, 8192));
    command->add_option("--seed", seed, "Random seed (scene, noise)")->capture_default_str();
  };

  CLI::App* crf_stack = simulate->add_subcommand(
      "crf-stack", "Exposure stack of a static scene: stack_NN.png, stack.txt (list file), crf_true.txt");
  add_common(crf_stack, stack.width, stack.height, stack.seed);
  crf_stack->add_option("--exposures", stack.num_exposures, "Number of exposures, geometric from min to max")
      ->capture_default_str()->check(CLI::Range(3, 1000));
  crf_stack->add_option("--min-exposure", stack.min_exposure_ms, "Shortest exposure, ms")->capture_default_str();
  crf_stack->add_option("--max-exposure", stack.max_exposure_ms, "Longest exposure, ms")->capture_default_str();
  crf_stack->add_option("--mid-electrons", stack.mid_grey_electrons, "Electrons collected at level 128 (shot noise)")
      ->capture_default_str();
  crf_stack->add_option("--read-noise", stack.read_noise_electrons, "Read noise, electrons (Gaussian)")
      ->capture_default_str();

  CLI::App* flat_field = simulate->add_subcommand(
      "flat-field", "Flat-field frames under a moving lighting gradient: flat_NN.png, flat.txt, true_vignetting.exr, "
                    "crf.txt");
  add_common(flat_field, flat.width, flat.height, flat.seed);
  flat_field->add_option("--frames", flat.num_frames, "Number of frames")->capture_default_str()->check(
      CLI::Range(3, 10000));
  flat_field->add_option("--min-gradient", flat.min_gradient, "Smallest lighting gradient across the image (relative)")
      ->capture_default_str();
  flat_field->add_option("--max-gradient", flat.max_gradient, "Largest lighting gradient across the image (relative)")
      ->capture_default_str();

  return RunTool(app, context, argc, argv, [&] {
    const CameraResponseModel response = BuiltinResponseModel(response_name);
    crf_stack->parsed() ? stack.Check() : flat.Check();  // before anything is created
    if (std::filesystem::exists(output) && !std::filesystem::is_directory(output))
      ThrowFileError(output, "exists and is not a directory");
    std::filesystem::create_directories(output);
    if (crf_stack->parsed()) {
      const SimulatedStack data = SimulateExposureStack(response, stack);
      const auto list = WriteSimulatedStack(data, output);
      WriteInverseResponse(output / "crf_true.txt", response.ToInverseResponse(),
                           {"ground truth of hdrslam-capture simulate crf-stack --response " + response_name});
      spdlog::info("wrote {} images {}x{} and {}", data.images.size(), stack.width, stack.height, list.string());
    } else {
      const SimulatedFlatField data = SimulateFlatField(response, flat);
      const auto list = WriteSimulatedFlatField(data, response, output);
      spdlog::info("wrote {} flat-field frames {}x{} and {}", data.images.size(), flat.width, flat.height,
                   list.string());
    }
    return 0;
  });
}
