#include "capture_cli.h"

#include <cmath>
#include <fstream>
#include <tuple>
#include <utility>

#include <nlohmann/json.hpp>

#include "hdrslam/capture/map_controller.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

void AddSyntheticOptions(CLI::App& app, CaptureCli& cli) {
  const std::string group = "Synthetic source (synthetic:SCENE and simulate)";
  SyntheticSourceOptions& s = cli.synthetic;
  app.add_option("--response", s.response,
                 "Camera response of the virtual camera: a built-in model (s-curve, gamma-knee, compressive, srgb, "
                 "linear) or a CRF file")->capture_default_str()->group(group);
  app.add_option("--vignetting", s.vignetting,
                 "Vignetting of the virtual camera: 'builtin', 'none' or an EXR map of the camera's size")
      ->capture_default_str()->group(group);
  app.add_option("--camera", cli.camera_yaml, "camera.yaml with the virtual camera's intrinsics (default: 640x480, "
                                              "f = 525 px)")->check(CLI::ExistingFile)->group(group);
  app.add_option("--trajectory", s.trajectory, "TUM trajectory file for the virtual camera (default: a built-in path)")
      ->check(CLI::ExistingFile)->group(group);
  app.add_option("--path", cli.path_kind, "Built-in path when no --trajectory: static, handheld, orbit, pan, circuit (a lap that turns 360 degrees)")
      ->capture_default_str()->check(CLI::IsMember({"static", "handheld", "orbit", "pan", "circuit"}))->group(group);
  app.add_option("--duration", s.path.duration_s, "Length of the built-in path, seconds")
      ->capture_default_str()->check(CLI::Range(0.0, 3600.0))->group(group);
  app.add_option("--speed", s.path.speed_m_s, "Mean speed of the built-in path, m/s")
      ->capture_default_str()->check(CLI::Range(0.0, 5.0))->group(group);
  app.add_option("--fps", s.frame_rate_hz, "Frame rate of the virtual camera, frames/s")
      ->capture_default_str()->check(CLI::Range(0.1, 1000.0))->group(group);
  app.add_option("--seed", s.camera.seed, "Random seed of the sensor noise and the built-in path")
      ->capture_default_str()->group(group);
  app.add_flag("--motion-blur", s.camera.motion_blur.enabled,
               "Render motion blur over the exposure time (slower: up to 8 renders per frame)")->group(group);
  app.add_flag("--no-noise", cli.no_noise, "No sensor or depth noise (quantisation and saturation stay)")->group(group);
  app.add_option("--min-exposure-limit", s.camera.limits.min_exposure_ms, "Shortest exposure the camera can do, ms")
      ->capture_default_str()->group(group);
  app.add_option("--max-exposure-limit", s.camera.limits.max_exposure_ms, "Longest exposure the camera can do, ms")
      ->capture_default_str()->group(group);
  app.add_option("--max-gain-limit", s.camera.limits.max_gain, "Highest gain the camera can do (linear factor)")
      ->capture_default_str()->group(group);
  app.add_option("--texel", s.scene_options.cache_texel_m, "Spacing of the baked lighting samples, metres")
      ->capture_default_str()->check(CLI::Range(0.001, 1.0))->group(group);
  const std::string perturbations = "Perturbations (synthetic source; for tracking-loss tests)";
  app.add_option("--blackout", cli.blackouts,
                 "START_S:DURATION_S: colour and depth all zero for the frames from START_S seconds after the first "
                 "frame for DURATION_S seconds (the camera still reports its exposure); repeatable")
      ->group(perturbations);
  app.add_option("--whip-pan", cli.whip_pan,
                 "START_S:DURATION_S: a whip pan inserted into the built-in path, a fast yaw about world up out by "
                 "--whip-angle and back over DURATION_S seconds from START_S seconds after the first frame (mean yaw "
                 "rate 2 x angle / duration)")
      ->group(perturbations);
  app.add_option("--whip-angle", s.path.whip_angle_deg, "Peak yaw of the whip pan, degrees (positive: to the left)")
      ->capture_default_str()->check(CLI::Range(-180.0, 180.0))->group(perturbations);
}

namespace {

// "START_S:DURATION_S" -> (start, duration), both finite, start >= 0, duration > 0; a usage error otherwise.
std::pair<double, double> ParseSpan(const std::string& flag, const std::string& text) {
  const auto fail = [&] {
    throw CLI::ValidationError(flag, "'" + text + "' is not START_S:DURATION_S (seconds, start >= 0, duration > 0)");
  };
  const std::size_t colon = text.find(':');
  if (colon == std::string::npos) fail();
  double values[2];
  const std::string parts[2] = {text.substr(0, colon), text.substr(colon + 1)};
  for (int k = 0; k < 2; ++k) {
    std::size_t used = 0;
    try {
      values[k] = std::stod(parts[k], &used);
    } catch (const std::exception&) {
      fail();
    }
    if (used != parts[k].size() || !std::isfinite(values[k])) fail();
  }
  if (values[0] < 0.0 || values[1] <= 0.0) fail();
  return {values[0], values[1]};
}

}  // namespace

void AddControllerOptions(CLI::App& app, CaptureCli& cli) {
  const std::string group = "Exposure control";
  app.add_option("--controller", cli.controller,
                 "fixed: --exposure/--gain for every frame; schedule: --schedule cycled frame by frame; auto: a "
                 "camera's built-in auto exposure (steers the frame's mean or median level to --target, damped); map: "
                 "the paper's controller (eq. 6), the SLAM pipeline run live on the frames, each next exposure chosen "
                 "from the model's predicted saturation")
      ->capture_default_str()->check(CLI::IsMember({"fixed", "schedule", "auto", "map"}))->group(group);
  app.add_option("--schedule", cli.schedule.exposures_ms, "schedule: exposures cycled frame by frame, ms")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--exposure", cli.fixed.exposure_ms, "fixed: exposure time, ms")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--gain", cli.fixed.gain, "fixed, schedule: gain (linear factor)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--target", cli.automatic.target_level, "auto: target level of the metric, 0..255")
      ->capture_default_str()->check(CLI::Range(1.0, 254.0))->group(group);
  app.add_option("--metering", cli.metering, "auto: metric of the frame's green channel")
      ->capture_default_str()->check(CLI::IsMember({"mean", "median"}))->group(group);
  app.add_option("--damping", cli.automatic.damping, "auto: share of the log-exposure correction applied per frame")
      ->capture_default_str()->check(CLI::Range(0.01, 1.0))->group(group);
  app.add_option("--auto-max-exposure", cli.automatic.max_exposure_ms,
                 "auto: longest exposure it chooses before raising the gain, ms (motion blur)")
      ->capture_default_str()->group(group);
  app.add_option("--initial-exposure", cli.automatic.initial_exposure_ms, "auto, map: exposure of the first frame, ms")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--map-crf", cli.map_crf,
                 "map: CRF file the pipeline rectifies with (default: the synthetic camera's own response, else the "
                 "source's camera.yaml, else sRGB)")->check(CLI::ExistingFile)->group(group);
  app.add_option("--map-vignetting", cli.map_vignetting, "map: vignetting map the pipeline rectifies with (default as "
                                                         "--map-crf)")->check(CLI::ExistingFile)->group(group);
  AddMapControlOptions(app, cli.map);
}

SyntheticSourceOptions FinishSyntheticOptions(const CaptureCli& cli) {
  SyntheticSourceOptions options = cli.synthetic;
  if (cli.camera_yaml) options.camera.camera = ReadCameraYaml(*cli.camera_yaml);
  options.path.kind = PathKindFromString(cli.path_kind);
  options.path.seed = options.camera.seed;
  for (const std::string& text : cli.blackouts) {
    const auto [start_s, duration_s] = ParseSpan("--blackout", text);
    options.camera.blackouts.push_back({start_s, duration_s});
  }
  if (!cli.whip_pan.empty()) {
    if (options.trajectory) throw CLI::ValidationError("--whip-pan", "applies to the built-in paths, not --trajectory");
    std::tie(options.path.whip_start_s, options.path.whip_duration_s) = ParseSpan("--whip-pan", cli.whip_pan);
  }
  if (cli.no_noise) {
    options.camera.noise.enabled = false;
    options.camera.depth.enabled = false;
  }
  options.Check();
  return options;
}

std::unique_ptr<ExposureController> MakeController(const CaptureCli& cli, const FrameSource& source,
                                                   const SyntheticSourceOptions& synthetic) {
  if (cli.controller == "map") {
    MapControllerOptions options;
    SlamCli map = cli.map;
    options.slam = FinishSlamOptions(map);
    options.slam.initial_exposure_ms = cli.automatic.initial_exposure_ms;
    options.gain = cli.fixed.gain;
    return MakeMapControllerForSource(options, source, {cli.map_crf, cli.map_vignetting}, synthetic);
  }
  if (cli.controller == "fixed") return MakeFixedController(cli.fixed);
  if (cli.controller == "schedule") {
    ScheduleControllerOptions options = cli.schedule;
    options.gain = cli.fixed.gain;
    return MakeScheduleController(options);
  }
  AutoControllerOptions options = cli.automatic;
  options.metering = MeteringModeFromString(cli.metering);
  return MakeAutoController(options);
}

}  // namespace hdrslam
