// hdrslam-calibrate-vignetting: per-pixel vignetting map V(u) from flat-field frames or a posed RGB-D scene.
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/vignetting_calibration.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/heatmap.h"
#include "hdrslam/version.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  namespace fs = std::filesystem;
  CLI::App app{"Calibrate the per-pixel vignetting map V(u) in (0, 1] (eq. (1)) of an RGB camera, per channel, "
               "from 8-bit images linearised with a known CRF. flat-field assumes the mean lighting gradient over the frames is "
               "zero (turn the camera between frames); the JSON report states the gauge."};
  ToolContext context;
  AddCommonOptions(app, context);
  app.require_subcommand(1);
  fs::path input, crf_path, output, plot, report, compare;
  FlatFieldCalibrationOptions flat;
  SceneCalibrationOptions scene;
  int frame_stride = 1;
  bool no_radial = false, no_gradient = false, overwrite = false;
  auto add_common = [&](CLI::App* sub) {
    sub->add_option("--crf", crf_path,
                    "Inverse response file (docs/formats.md, radical .crf or pcalib.txt) [default: the sequence's "
                    "camera.yaml crf when the input is a sequence directory, else the sRGB curve with a warning]");
    sub->add_option("-o,--output", output,
                    "Output vignetting map: OpenEXR, float R G B in (0, 1]; refused if it exists, unless --overwrite")
        ->required();
    sub->add_flag("--overwrite", overwrite,
                  "Replace existing output files (-o, --plot, --report); an input (the list, a frame, --crf, "
                  "--compare) is never replaced");
    sub->add_option("--plot", plot, "Write a heat-map PNG of the three channels with a colour bar");
    sub->add_option("--report", report, "Write a JSON report (per-channel fit, frame terms, radial model)");
    sub->add_flag("--no-radial", no_radial, "Skip the comparison fit of the radial polynomial V(r)");
    sub->add_option("--compare", compare, "A reference map (e.g. ground truth EXR): logs the per-pixel RMS "
                                          "relative difference, per channel");
  };
  CLI::App* flat_cmd = app.add_subcommand(
      "flat-field", "Frames of a uniform surface (white paper, diffuser) at known exposures, camera turned between "
                    "frames so the lighting gradient points in varying directions");
  flat_cmd->add_option("INPUT", input, "List file ('path exposure_ms' lines) or sequence directory with exposure.txt")
      ->required();
  add_common(flat_cmd);
  flat_cmd->add_option("--cell-size", flat.cell_size_px, "Cell side of the joint gain/gradient fit, pixels")
      ->capture_default_str()->check(CLI::Range(1, 256));
  flat_cmd->add_option("--loss-scale", flat.loss_scale, "Cauchy loss scale, in units of --noise-sigma")
      ->capture_default_str()->check(CLI::PositiveNumber);
  flat_cmd->add_option("--noise-sigma", flat.noise_sigma, "Expected relative noise of a cell mean (log units)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  flat_cmd->add_option("--normalize-sigma", flat.normalize_sigma_px,
                       "Gaussian sigma of the copy whose maximum scales the map to 1, pixels")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  flat_cmd->add_flag("--no-gradient", no_gradient, "Fit per-frame gains only (lighting assumed uniform)");
  CLI::App* scene_cmd = app.add_subcommand(
      "scene", "Sequence directory of a static textured scene with depth, groundtruth.txt poses and exposure.txt");
  scene_cmd->add_option("SEQDIR", input, "Sequence directory (docs/formats.md)")->required();
  add_common(scene_cmd);
  scene_cmd->add_option("--grid-spacing", scene.grid_spacing_px, "Spacing of the log V grid nodes, pixels")
      ->capture_default_str()->check(CLI::Range(2, 512));
  scene_cmd->add_option("--sample-step", scene.sample_step_px, "Keyframe pixels sampled every n pixels")
      ->capture_default_str()->check(CLI::PositiveNumber);
  scene_cmd->add_option("--keyframe-stride", scene.keyframe_stride, "Every n-th frame seeds surface points")
      ->capture_default_str()->check(CLI::PositiveNumber);
  scene_cmd->add_option("--frame-stride", frame_stride, "Use every n-th frame of the sequence [default: 1]")
      ->check(CLI::PositiveNumber);
  scene_cmd->add_option("--max-points", scene.max_points, "Cap on surface points")
      ->capture_default_str()->check(CLI::Range(10, 10000000));
  scene_cmd->add_option("--curvature-sigma", scene.curvature_sigma,
                        "Smoothness prior: expected |d2 log V / dx2|, x in units of the longer image side")
      ->capture_default_str()->check(CLI::PositiveNumber);
  scene_cmd->add_option("--depth-tolerance", scene.depth_tolerance, "Occlusion test, relative depth difference")
      ->capture_default_str()->check(CLI::Range(0.001, 0.5));

  auto check_options = [&] {
    flat.fit_gradient = !no_gradient;
    flat.radial.enabled = scene.radial.enabled = !no_radial;
    flat.Check();
    scene.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    // Everything is validated before any work: options (check_options), output paths, the CRF, then all inputs.
    const bool flat_mode = flat_cmd->parsed();
    if (output.extension() != ".exr") ThrowFileError(output, "the vignetting map is written as OpenEXR (.exr)");
    if (!plot.empty() && plot.extension() != ".png") ThrowFileError(plot, "the heat map is written as PNG (.png)");
    // The frames' files (from the list or the sequence's index, no pixels read) are inputs no output may replace.
    std::vector<fs::path> inputs = {input, crf_path, compare};
    RethrowNamingFile(input, [&] {
      if (flat_mode) {
        for (const StackImage& image : ReadExposureStack(input).images) inputs.push_back(image.path);
        return;
      }
      if (!fs::is_directory(input)) ThrowFileError(input, "not a sequence directory");
      SequenceReadOptions read_options;
      read_options.require_depth = true;
      const Sequence sequence = ReadSequence(input, read_options);
      for (const SequenceFrame& frame : sequence.frames) {
        inputs.push_back(frame.rgb);
        if (frame.depth) inputs.push_back(*frame.depth);
      }
      if (sequence.camera.crf) inputs.push_back(*sequence.camera.crf);
    });
    AtomicOutputs outputs(overwrite, inputs);  // all or nothing
    const auto output_temp = outputs.Add(output);
    const auto plot_temp = outputs.Add(plot);
    const auto report_temp = outputs.Add(report);
    std::optional<VignettingMap> reference;
    if (!compare.empty()) reference = ReadVignetting(compare);
    // The CRF: --crf, else a sequence directory's camera.yaml, else sRGB with a warning.
    auto load_crf = [&](const std::optional<fs::path>& fallback) {
      if (!crf_path.empty()) return ReadInverseResponse(crf_path);
      if (fallback) {
        crf_path = *fallback;
        return ReadInverseResponse(crf_path);
      }
      spdlog::warn("no --crf given: assuming the sRGB transfer curve; calibrate the response for real results");
      crf_path = "srgb";
      return InverseResponse::Srgb();
    };
    const VignettingCalibrationResult result = RethrowNamingFile(input, [&] {
      // The CRF is resolved from a sequence directory's camera.yaml before any image is read.
      std::optional<fs::path> yaml_crf;
      if (crf_path.empty() && fs::is_directory(input) && fs::exists(input / "camera.yaml"))
        yaml_crf = ReadCameraYaml(input / "camera.yaml").crf;
      const InverseResponse crf = load_crf(yaml_crf);
      if (flat_mode) return CalibrateVignettingFlatField(LoadFlatFieldFrames(input), crf, flat);
      CameraInfo camera;
      const std::vector<SceneFrame> frames = LoadSceneFrames(input, &camera, frame_stride);
      return CalibrateVignettingFromScene(frames, camera, crf, scene);
    });
    if (!result.ok) {
      spdlog::error("{}: {}", input.string(), result.BriefReport());
      return 1;
    }
    spdlog::info("{}", result.BriefReport());
    if (reference) {
      if (reference->factors().size() != result.map.size())
        ThrowFileError(compare, fmt::format("reference map is {}x{}, the calibrated one {}x{}", reference->width(),
                                            reference->height(), result.map.cols, result.map.rows));
      const auto rms = RmsRelativeError(result.map, reference->factors());
      spdlog::info("difference to {}: per-pixel RMS relative R {:.3f}% G {:.3f}% B {:.3f}%", compare.string(),
                   100 * rms[0], 100 * rms[1], 100 * rms[2]);
    }
    WriteVignetting(output_temp, VignettingMap(result.map));
    if (!plot.empty()) {
      std::vector<cv::Mat> planes;
      cv::split(result.map, planes);
      HeatmapOptions heatmap;
      heatmap.title = "vignetting V(u), " + result.mode;
      WriteImage(plot_temp, RenderHeatmap(planes, {"R", "G", "B"}, heatmap));
    }
    if (!report.empty()) {
      nlohmann::json json = result.ToJson();
      json["input"] = input.string();
      json["crf"] = crf_path.string();
      json["output"] = output.string();
      json["version"] = HDRSLAM_VERSION;
      WriteTextFileAtomic(report_temp, json.dump(2) + "\n");
    }
    outputs.CommitAll();
    spdlog::info("wrote {}", output.string());
    return 0;
  });
}
