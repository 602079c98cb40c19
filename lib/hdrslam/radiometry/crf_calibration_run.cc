#include "hdrslam/radiometry/crf_calibration_run.h"

#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/provenance.h"
#include "hdrslam/version.h"

namespace hdrslam {

CrfCalibrationRun CalibrateCrfFiles(const CrfCalibrationFiles& files, const CrfCalibrationOptions& options) {
  if (!files.plot.empty() && files.plot.extension() != ".png")
    ThrowFileError(files.plot, "the plot is written as PNG (.png)");
  if (!files.report.empty() && files.report.extension() != ".json")
    ThrowFileError(files.report, "the report is JSON (.json)");
  if (!files.outliers.empty() && files.outliers.extension() != ".png")
    ThrowFileError(files.outliers, "the outlier mask is written as PNG (.png)");
  const ExposureStack stack = ReadExposureStack(files.input);  // the list only: no pixels read yet
  std::vector<std::filesystem::path> inputs = {files.input, files.compare};
  for (const StackImage& image : stack.images) inputs.push_back(image.path);
  AtomicOutputs outputs(files.overwrite, inputs);  // all or nothing
  const auto output_temp = outputs.Add(files.output);
  const auto plot_temp = outputs.Add(files.plot);
  const auto report_temp = outputs.Add(files.report);
  const auto outliers_temp = outputs.Add(files.outliers);
  CrfCalibrationRun run;
  if (!files.compare.empty()) run.reference = ReadInverseResponse(files.compare);

  const std::vector<cv::Mat> images = LoadStackImages(stack);
  std::vector<double> exposures;
  for (const auto& image : stack.images) exposures.push_back(image.exposure_ms);
  run.num_images = static_cast<int>(images.size());
  run.result = RethrowNamingFile(files.input, [&] { return CalibrateCrf(images, exposures, options); });
  const CrfCalibrationResult& result = run.result;
  if (!result.ok) return run;

  WriteInverseResponse(output_temp, result.response,
                       {fmt::format("hdrslam-calibrate-crf {} on {} ({} images), {}", HDRSLAM_VERSION,
                                    files.input.filename().string(), images.size(),
                                    FormatProvenanceTime("%Y-%m-%dT%H:%M:%SZ")),
                        result.BriefReport(/*with_seconds=*/false)});
  if (!files.plot.empty())
    WriteImage(plot_temp, RenderResponsePlot(result.response, run.reference ? &*run.reference : nullptr,
                                             files.compare.filename()));
  if (!files.outliers.empty()) WriteImage(outliers_temp, result.outlier_mask);
  if (!files.report.empty()) {
    nlohmann::json json = result.ToJson();
    json["input"] = files.input.string();
    json["output"] = files.output.string();
    WriteTextFileAtomic(report_temp, json.dump(2) + "\n");
  }
  outputs.CommitAll();
  return run;
}

}  // namespace hdrslam
