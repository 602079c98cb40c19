#include "hdrslam/radiometry/crf_calibration_run.h"

#include <ostream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/provenance.h"
#include "hdrslam/version.h"

namespace hdrslam {

CrfCalibrationRun CalibrateCrfFiles(const CrfCalibrationFiles& files, const CrfCalibrationOptions& options,
                                    std::istream& in, std::ostream& out) {
  if (!files.plot.empty() && files.plot.extension() != ".png")
    ThrowFileError(files.plot, "the plot is written as PNG (.png)");
  if (!files.report.empty() && files.report.extension() != ".json")
    ThrowFileError(files.report, "the report is JSON (.json)");
  if (!files.outliers.empty() && files.outliers.extension() != ".png")
    ThrowFileError(files.outliers, "the outlier mask is written as PNG (.png)");
  const bool to_stdout = files.output == "-";
  const ExposureStack stack = ReadStackInput(files.input, in);  // the list only: no pixels read yet
  std::vector<std::filesystem::path> inputs = {files.compare};
  for (const std::filesystem::path& path : files.input.paths) inputs.push_back(path);
  for (const StackImage& image : stack.images) inputs.push_back(image.path);
  AtomicOutputs outputs(files.overwrite, inputs);  // all or nothing
  const auto output_temp = to_stdout ? std::filesystem::path() : outputs.Add(files.output);
  const auto plot_temp = outputs.Add(files.plot);
  const auto report_temp = outputs.Add(files.report);
  const auto outliers_temp = outputs.Add(files.outliers);
  CrfCalibrationRun run;
  if (!files.compare.empty()) run.reference = ReadInverseResponse(files.compare);

  LoadedStack loaded = LoadStack(stack);
  const cv::Size size = loaded.images.front().size();
  if (files.align) {
    run.alignment = RethrowNamingFile(stack.source, [&] {
      return AlignExposureStack(loaded.images, loaded.exposures_ms, files.alignment);
    });
    spdlog::info("{}", run.alignment->BriefReport());
    loaded.images = CropToCommon(loaded.images, *run.alignment);
  }
  run.num_images = static_cast<int>(loaded.images.size());
  run.result = RethrowNamingFile(stack.source, [&] { return CalibrateCrf(loaded.images, loaded.exposures_ms, options); });
  CrfCalibrationResult& result = run.result;
  if (run.alignment && !result.outlier_mask.empty())
    result.outlier_mask = PlaceInReference(result.outlier_mask, *run.alignment, size);
  if (!result.ok) return run;

  const std::string crf_text = FormatInverseResponse(
      result.response, {fmt::format("hdrslam-calibrate-crf {} on {} ({} images), {}", HDRSLAM_VERSION,
                                    StackInputName(files.input), loaded.images.size(),
                                    FormatProvenanceTime("%Y-%m-%dT%H:%M:%SZ")),
                        result.BriefReport(/*with_seconds=*/false)});
  if (!to_stdout) WriteTextFileAtomic(output_temp, crf_text);
  if (!files.plot.empty())
    WriteImage(plot_temp, RenderResponsePlot(result.response, run.reference ? &*run.reference : nullptr,
                                             files.compare.filename()));
  if (!files.outliers.empty()) WriteImage(outliers_temp, result.outlier_mask);
  if (!files.report.empty()) {
    nlohmann::json json = result.ToJson();
    json["input"] = stack.source.string();
    json["output"] = files.output.string();
    if (run.alignment) json["alignment"] = run.alignment->ToJson();
    WriteTextFileAtomic(report_temp, json.dump(2) + "\n");
  }
  outputs.CommitAll();
  if (to_stdout) {
    out << crf_text << std::flush;
    if (!out) throw Error("stdout: cannot write the CRF (a closed pipe?)");
  }
  return run;
}

}  // namespace hdrslam
