// hdrslam-calibrate-vignetting: per-pixel vignetting map V(u) from flat-field frames or a posed RGB-D scene.
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/slam/rgbd_stream.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/heatmap.h"
#include "hdrslam/version.h"
#include "tool_common.h"

namespace {
namespace fs = std::filesystem;
using hdrslam::FlatFieldCalibrationOptions;
using hdrslam::SceneCalibrationOptions;

struct VignettingCli {
  CLI::App *flat_cmd = nullptr, *scene_cmd = nullptr;
  fs::path input, crf_path, output, plot, report, compare;
  FlatFieldCalibrationOptions flat;
  SceneCalibrationOptions scene;
  int frame_stride = 1;
  bool no_radial = false, no_gradient = false, overwrite = false;
};

// The flat-field and scene subcommands with their flags.
void AddModes(CLI::App& app, VignettingCli& cli) {
  app.require_subcommand(1);
  auto add_common = [&](CLI::App* sub) {
    sub->add_option("--crf", cli.crf_path,
                    "Inverse response file (docs/formats.md, radical .crf or pcalib.txt) [default: the sequence's "
                    "camera.yaml crf when the input is a sequence directory, else the sRGB curve with a warning]");
    sub->add_option("-o,--output", cli.output,
                    "Output vignetting map: OpenEXR, float R G B in (0, 1]; refused if it exists, unless --overwrite")
        ->required();
    sub->add_flag("--overwrite", cli.overwrite,
                  "Replace existing output files (-o, --plot, --report); an input (the list, a frame, --crf, "
                  "--compare) is never replaced");
    sub->add_option("--plot", cli.plot, "Write a heat-map PNG of the three channels with a colour bar");
    sub->add_option("--report", cli.report, "Write a JSON report (per-channel fit, frame terms, radial model)");
    sub->add_flag("--no-radial", cli.no_radial, "Skip the comparison fit of the radial polynomial V(r)");
    sub->add_option("--compare", cli.compare, "A reference map (e.g. ground truth EXR): logs the per-pixel RMS "
                                              "relative difference, per channel");
  };
  cli.flat_cmd = app.add_subcommand(
      "flat-field", "Frames of a uniform surface (white paper, diffuser) at known exposures, camera turned between "
                    "frames so the lighting gradient points in varying directions");
  cli.flat_cmd->add_option("INPUT", cli.input,
                           "List file ('path exposure_ms' lines) or sequence directory with exposure.txt")->required();
  add_common(cli.flat_cmd);
  cli.flat_cmd->add_option("--cell-size", cli.flat.cell_size_px, "Cell side of the joint gain/gradient fit, pixels")
      ->capture_default_str()->check(CLI::Range(1, 256));
  cli.flat_cmd->add_option("--loss-scale", cli.flat.loss_scale, "Cauchy loss scale, in units of --noise-sigma")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cli.flat_cmd->add_option("--noise-sigma", cli.flat.noise_sigma, "Expected relative noise of a cell mean (log units)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cli.flat_cmd->add_option("--normalize-sigma", cli.flat.normalize_sigma_px,
                           "Gaussian sigma of the copy whose maximum scales the map to 1, pixels")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  cli.flat_cmd->add_flag("--no-gradient", cli.no_gradient, "Fit per-frame gains only (lighting assumed uniform)");
  cli.scene_cmd = app.add_subcommand(
      "scene", "Sequence directory of a static textured scene with depth, groundtruth.txt poses and exposure.txt");
  cli.scene_cmd->add_option("SEQDIR", cli.input, "Sequence directory (docs/formats.md)")->required();
  add_common(cli.scene_cmd);
  cli.scene_cmd->add_option("--grid-spacing", cli.scene.grid_spacing_px, "Spacing of the log V grid nodes, pixels")
      ->capture_default_str()->check(CLI::Range(2, 512));
  cli.scene_cmd->add_option("--sample-step", cli.scene.sample_step_px, "Keyframe pixels sampled every n pixels")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cli.scene_cmd->add_option("--keyframe-stride", cli.scene.keyframe_stride, "Every n-th frame seeds surface points")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cli.scene_cmd->add_option("--frame-stride", cli.frame_stride, "Use every n-th frame of the sequence [default: 1]")
      ->check(CLI::PositiveNumber);
  cli.scene_cmd->add_option("--max-points", cli.scene.max_points, "Cap on surface points")
      ->capture_default_str()->check(CLI::Range(10, 10000000));
  cli.scene_cmd->add_option("--curvature-sigma", cli.scene.curvature_sigma,
                            "Smoothness prior: expected |d2 log V / dx2|, x in units of the longer image side")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cli.scene_cmd->add_option("--depth-tolerance", cli.scene.depth_tolerance, "Occlusion test, relative depth difference")
      ->capture_default_str()->check(CLI::Range(0.001, 0.5));
}

// The CRF: --crf, else a sequence directory's camera.yaml, else sRGB with a warning.
hdrslam::StreamCalibration LoadCrf(const VignettingCli& cli) {
  hdrslam::CameraInfo yaml;  // only its crf is looked at
  if (cli.crf_path.empty() && fs::is_directory(cli.input) && fs::exists(cli.input / "camera.yaml"))
    yaml.crf = hdrslam::ReadCameraYaml(cli.input / "camera.yaml").crf;
  const hdrslam::SrgbFallback srgb{
      "no --crf given: assuming the sRGB transfer curve; calibrate the response for real results", "srgb"};
  return hdrslam::LoadStreamCalibration(
      yaml, cli.crf_path.empty() ? std::nullopt : std::optional<fs::path>(cli.crf_path), std::nullopt, srgb);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace hdrslam;
  CLI::App app{"Calibrate the per-pixel vignetting map V(u) in (0, 1] (eq. (1)) of an RGB camera, per channel, "
               "from 8-bit images linearised with a known CRF. flat-field assumes the mean lighting gradient over the frames is "
               "zero (turn the camera between frames); the JSON report states the gauge."};
  ToolContext context;
  AddCommonOptions(app, context);
  VignettingCli cli;
  AddModes(app, cli);

  auto check_options = [&] {
    cli.flat.fit_gradient = !cli.no_gradient;
    cli.flat.radial.enabled = cli.scene.radial.enabled = !cli.no_radial;
    cli.flat.Check();
    cli.scene.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    // Everything is validated before any work: options (check_options), output paths, the CRF, then all inputs.
    const bool flat_mode = cli.flat_cmd->parsed();
    if (cli.output.extension() != ".exr")
      ThrowFileError(cli.output, "the vignetting map is written as OpenEXR (.exr)");
    if (!cli.plot.empty() && cli.plot.extension() != ".png")
      ThrowFileError(cli.plot, "the heat map is written as PNG (.png)");
    // The frames' files (from the list or the sequence's index, no pixels read) are inputs no output may replace.
    std::vector<fs::path> inputs = {cli.input, cli.crf_path, cli.compare};
    for (const fs::path& file : RethrowNamingFile(cli.input, [&] { return VignettingInputFiles(cli.input, flat_mode); }))
      inputs.push_back(file);
    AtomicOutputs outputs(cli.overwrite, inputs);  // all or nothing
    const auto output_temp = outputs.Add(cli.output);
    const auto plot_temp = outputs.Add(cli.plot);
    const auto report_temp = outputs.Add(cli.report);
    std::optional<VignettingMap> reference;
    if (!cli.compare.empty()) reference = ReadVignetting(cli.compare);
    const VignettingCalibrationResult result = RethrowNamingFile(cli.input, [&] {
      const StreamCalibration calibration = LoadCrf(cli);  // before any image is read
      cli.crf_path = calibration.crf_source;  // for the report
      const InverseResponse& crf = calibration.crf;
      if (flat_mode) return CalibrateVignettingFlatField(LoadFlatFieldFrames(cli.input), crf, cli.flat);
      CameraInfo camera;
      const std::vector<SceneFrame> frames = LoadSceneFrames(cli.input, &camera, cli.frame_stride);
      return CalibrateVignettingFromScene(frames, camera, crf, cli.scene);
    });
    if (!result.ok) {
      spdlog::error("{}: {}", cli.input.string(), result.BriefReport());
      return 1;
    }
    spdlog::info("{}", result.BriefReport());
    if (reference) {
      if (reference->factors().size() != result.map.size())
        ThrowFileError(cli.compare, fmt::format("reference map is {}x{}, the calibrated one {}x{}",
                                                reference->width(), reference->height(), result.map.cols,
                                                result.map.rows));
      const auto rms = RmsRelativeError(result.map, reference->factors());
      spdlog::info("difference to {}: per-pixel RMS relative R {:.3f}% G {:.3f}% B {:.3f}%", cli.compare.string(),
                   100 * rms[0], 100 * rms[1], 100 * rms[2]);
    }
    WriteVignetting(output_temp, VignettingMap(result.map));
    if (!cli.plot.empty()) {
      std::vector<cv::Mat> planes;
      cv::split(result.map, planes);
      HeatmapOptions heatmap;
      heatmap.title = "vignetting V(u), " + result.mode;
      WriteImage(plot_temp, RenderHeatmap(planes, {"R", "G", "B"}, heatmap));
    }
    if (!cli.report.empty()) {
      nlohmann::json json = result.ToJson();
      json["input"] = cli.input.string();
      json["crf"] = cli.crf_path.string();
      json["output"] = cli.output.string();
      json["version"] = HDRSLAM_VERSION;
      WriteTextFileAtomic(report_temp, json.dump(2) + "\n");
    }
    outputs.CommitAll();
    spdlog::info("wrote {}", cli.output.string());
    return 0;
  });
}
