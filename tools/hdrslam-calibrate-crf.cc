// hdrslam-calibrate-crf: camera response (CRF) calibration from an exposure stack of a static scene.
#include <ctime>

#include <spdlog/spdlog.h>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/provenance.h"
#include "hdrslam/version.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  CLI::App app{
      "Calibrate the inverse camera response U(I) = f^-1(I) per channel from >= 3 differently exposed 8-bit images "
      "of a static scene (Debevec-Malik model fitted with Ceres, robust loss, smoothness prior, monotone result).\n"
      "INPUT is a list file ('path exposure_ms' lines) or a sequence directory (rgb.txt + exposure.txt) recorded by "
      "a static camera. Output: the CRF text file of docs/formats.md."};
  ToolContext context;
  AddCommonOptions(app, context);
  std::filesystem::path input, output, plot, report, compare, outliers;
  CrfCalibrationOptions options;
  std::vector<int> valid_range;
  bool overwrite = false;
  app.add_option("INPUT", input, "Exposure stack: list file or sequence directory")->required();
  app.add_option("-o,--output", output,
                 "Output CRF file (text, docs/formats.md); refused if it exists, unless --overwrite")->required();
  app.add_flag("--overwrite", overwrite,
               "Replace existing output files (-o, --plot, --report, --outliers); an input (the list file, an image, --compare) "
               "is never replaced");
  app.add_option("--plot", plot, "Write a PNG plot of the three curves (linear and log axes; a difference panel with --compare)");
  app.add_option("--report", report, "Write a JSON report (samples per level, residuals, Ceres summaries)");
  app.add_option("--outliers", outliers,
                 "Write an 8-bit PNG mask of the image size: 255 where a pixel's observation in some image is an "
                 "outlier (in two channels, or its only valid one), 0 elsewhere");
  app.add_option("--compare", compare,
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

  auto check_options = [&] {
    if (valid_range.size() == 2) {
      if (valid_range[1] - valid_range[0] < 8)
        throw CLI::ValidationError("--valid-range", "needs LO < HI and at least 8 levels");
      options.valid_min = valid_range[0], options.valid_max = valid_range[1];
    }
    options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    if (!plot.empty() && plot.extension() != ".png") ThrowFileError(plot, "the plot is written as PNG (.png)");
    if (!report.empty() && report.extension() != ".json") ThrowFileError(report, "the report is JSON (.json)");
    if (!outliers.empty() && outliers.extension() != ".png")
      ThrowFileError(outliers, "the outlier mask is written as PNG (.png)");
    const ExposureStack stack = ReadExposureStack(input);  // the list only: no pixels read yet
    std::vector<std::filesystem::path> inputs = {input, compare};
    for (const StackImage& image : stack.images) inputs.push_back(image.path);
    AtomicOutputs outputs(overwrite, inputs);  // all or nothing
    const auto output_temp = outputs.Add(output);
    const auto plot_temp = outputs.Add(plot);
    const auto report_temp = outputs.Add(report);
    const auto outliers_temp = outputs.Add(outliers);
    std::optional<InverseResponse> reference;
    if (!compare.empty()) reference = ReadInverseResponse(compare);

    const std::vector<cv::Mat> images = LoadStackImages(stack);
    std::vector<double> exposures;
    for (const auto& image : stack.images) exposures.push_back(image.exposure_ms);
    const CrfCalibrationResult result = NamingInput(input, [&] { return CalibrateCrf(images, exposures, options); });
    if (!result.ok) {
      spdlog::error("{}: {}", input.string(), result.message);
      spdlog::error("{}: {}; {}", input.string(), result.BriefReport(), result.OutlierReport());
      return 1;
    }
    spdlog::info("{}", result.BriefReport());
    spdlog::info("{}", result.OutlierReport());
    if (reference) {
      const CrfError difference = CompareInverseResponse(result.response.table(), reference->table());
      spdlog::info("difference to {} over levels 5..250 after a per-channel scale fit: {}", compare.string(),
                   difference.BriefReport());
    }

    // The header's date is the provenance time (SOURCE_DATE_EPOCH when set); the fit's line leaves out its
    // duration, so the same inputs give the same file.
    WriteInverseResponse(output_temp, result.response,
                         {fmt::format("hdrslam-calibrate-crf {} on {} ({} images), {}", HDRSLAM_VERSION,
                                      input.filename().string(), images.size(),
                                      FormatProvenanceTime("%Y-%m-%dT%H:%M:%SZ")),
                          result.BriefReport(/*with_seconds=*/false)});
    if (!plot.empty())
      WriteImage(plot_temp,
                 RenderResponsePlot(result.response, reference ? &*reference : nullptr, compare.filename()));
    if (!outliers.empty()) WriteImage(outliers_temp, result.outlier_mask);
    if (!report.empty()) {
      nlohmann::json json = result.ToJson();
      json["input"] = input.string();
      json["output"] = output.string();
      WriteTextFileAtomic(report_temp, json.dump(2) + "\n");
    }
    outputs.CommitAll();
    spdlog::info("wrote {}", output.string());
    return 0;
  });
}
