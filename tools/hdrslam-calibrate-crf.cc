// hdrslam-calibrate-crf: camera response (CRF) calibration from an exposure stack of a static scene.
#include <iostream>

#include <spdlog/spdlog.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/radiometry/crf_calibration_run.h"
#include "tool_common.h"

namespace {

void AddInputFlags(CLI::App& app, hdrslam::CrfCalibrationFiles& files, std::string& unit) {
  app.add_option("INPUT", files.input.paths,
                 "Exposure stack: a list file ('path exposure_ms' lines), '-' (a list on stdin, paths relative to "
                 "the working directory), a recorded stack directory (rgb.txt + exposure.txt), a directory of "
                 "images, or >= 3 images (exposure from EXIF: ExposureTime, FNumber, ISO)")->required();
  app.add_option("--exposure-unit", unit,
                 "Unit of a list's exposure column: ms, or s (seconds, also as a shutter fraction like 1/250)")
      ->capture_default_str()->check(CLI::IsMember({"ms", "s"}));
  app.add_flag("--align", files.align,
               "Register a hand-held bracket first (OpenCV AlignMTB, integer shifts to the median exposure; logged "
               "and in --report); the fit uses the area all images cover");
}

void AddCalibrationFlags(CLI::App& app, hdrslam::CrfCalibrationFiles& files, hdrslam::CrfCalibrationOptions& options,
                         std::vector<int>& valid_range) {
  app.add_option("-o,--output", files.output,
                 "Output CRF file (text, docs/formats.md), '-' = stdout (logs stay on stderr); refused if it exists, "
                 "unless --overwrite")->required();
  app.add_flag("--overwrite", files.overwrite,
               "Replace existing output files (-o, --plot, --report, --outliers); an input (the list file, an image, --compare) "
               "is never replaced");
  app.add_option("--plot", files.plot, "Write a PNG plot of the three curves (linear and log axes; a difference panel with --compare)");
  app.add_option("--report", files.report, "Write a JSON report (samples per level, residuals, Ceres summaries)");
  app.add_option("--outliers", files.outliers,
                 "Write an 8-bit PNG mask of the image size: 255 where a pixel's observation in some image is an "
                 "outlier (in two channels, or its only valid one), 0 elsewhere");
  app.add_option("--compare", files.compare,
                 "A reference CRF (e.g. ground truth): logs the difference and draws it dashed in the plot");
  app.add_option("--valid-range", valid_range, "Inclusive levels LO HI that carry information [default: detected]")
      ->expected(2)->check(CLI::Range(0, 255));
  app.add_option("--samples-per-level", options.samples_per_level,
                 "Target observations per level and channel (stratified sampling)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--max-pixels", options.max_pixels, "Upper bound on pass 1's stratified sample, pixels")
      ->capture_default_str()->check(CLI::Range(10, 10000000));
  app.add_option("--min-samples", options.min_samples_per_level, "Report levels with fewer observations than this")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--smoothness", options.smoothness,
                 "Weight of the second-difference prior on log U, relative to a typical level's data (0 = none)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--robust-scale", options.robust_loss_scale, "Huber loss threshold (log-exposure units)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--dilation", options.saturation_dilation_px,
                 "Pixels around an overexposed pixel excluded too (blooming), in pixels")
      ->capture_default_str()->check(CLI::Range(0, 50));
  app.add_flag_callback("--mask-all-channels", [&options] { options.admit_cross_saturated = false; },
                        "Where one channel is overexposed, mask the pixel's other channels at every level too. By "
                        "default a channel with sparse levels keeps those observations (a less sensitive channel's "
                        "shoulder); use this for a camera whose demosaicing or blooming shifts the other channels where "
                        "one clips");
  app.add_option("--monotonicity-tolerance", options.monotonicity_tolerance,
                 "Levels a pixel may fall as the exposure grows before both observations count as outliers "
                 "(-1 = no check)")
      ->capture_default_str()->check(CLI::Range(-1, 255));
  app.add_option("--groups", options.irradiance_groups,
                 "Pass 2: samples of equal irradiance that all pixels are grouped into (0 = sampled pixels only)")
      ->capture_default_str()->check(CLI::Range(0, 1000000));
  app.add_option("--seed", options.seed, "Seed of the pixel sampling")->capture_default_str();
  app.add_option("--max-residual", options.max_residual_rms,
                 "Fail when the inliers' residual RMS exceeds this (log units; good stacks give 0.05-0.2). Inliers: "
                 "observations within 3 robust sigmas (MAD) of the fit; outliers (fill, moved pixels) do not count")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--min-inlier-fraction", options.min_inlier_fraction,
                 "Fail when a channel has fewer inliers than this fraction of its observations")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  app.add_option("--constant-tolerance", options.constant_tolerance,
                 "Exclude pixels within this many levels in every image although the exposure varies > 4x (fill, "
                 "clipped borders; -1 = keep them)")
      ->capture_default_str()->check(CLI::Range(-1, 255));
}

}  // namespace

int main(int argc, char** argv) {
  using namespace hdrslam;
  CLI::App app{
      "Calibrate the inverse camera response U(I) = f^-1(I) per channel from >= 3 differently exposed 8-bit images "
      "of a static scene (Debevec-Malik model fitted with Ceres, robust loss, smoothness prior, monotone result).\n"
      "INPUT is a list file ('path exposure_ms' lines), '-' (the list on stdin), a sequence directory (rgb.txt + "
      "exposure.txt) recorded by a static camera, a directory of images or three or more images with EXIF exposure "
      "tags (docs/formats.md \"Exposure stack input\"). Output: the CRF text file of docs/formats.md."};
  ToolContext context;
  AddCommonOptions(app, context);
  CrfCalibrationFiles files;
  CrfCalibrationOptions options;
  std::vector<int> valid_range;
  std::string unit = "ms";
  AddInputFlags(app, files, unit);
  AddCalibrationFlags(app, files, options, valid_range);

  auto check_options = [&] {
    if (valid_range.size() == 2) {
      if (valid_range[1] - valid_range[0] < 8)
        throw CLI::ValidationError("--valid-range", "needs LO < HI and at least 8 levels");
      options.valid_min = valid_range[0], options.valid_max = valid_range[1];
    }
    files.input.unit = FromName(unit, kExposureUnitNames, "exposure unit");
    options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    const CrfCalibrationRun run = CalibrateCrfFiles(files, options, std::cin, std::cout);
    const CrfCalibrationResult& result = run.result;
    if (!result.ok) {
      const auto& paths = files.input.paths;  // as given, or "<stdin>", or "FIRST (+N images)"
      const std::string input = paths.size() == 1 && paths[0] != "-" ? paths[0].string() : StackInputName(files.input);
      spdlog::error("{}: {}", input, result.message);
      spdlog::error("{}: {}; {}", input, result.BriefReport(), result.OutlierReport());
      return 1;
    }
    spdlog::info("{}", result.BriefReport());
    spdlog::info("{}", result.OutlierReport());
    if (run.reference) {
      const CrfError difference = CompareInverseResponse(result.response.table(), run.reference->table());
      spdlog::info("difference to {} over levels 5..250 after a per-channel scale fit: {}", files.compare.string(),
                   difference.BriefReport());
    }
    spdlog::info("wrote {}", files.output == "-" ? std::string("the CRF to stdout") : files.output.string());
    return 0;
  });
}
