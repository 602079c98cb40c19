// CRF calibration benchmark (issue: foundation). For each synthetic stack of calib_data/bench/crf_bench.yaml:
// hdrslam's Ceres fit vs OpenCV's CalibrateDebevec and CalibrateRobertson (their defaults) on the same
// images: max error over levels 5..250 after a per-channel scale fit (% of range), and wall time (median of
// N runs, images preloaded). Usage: crf_bench [CONFIG.yaml] [--runs N] [--quick]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "hdrslam/eval/calibration_metrics.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/calibration_stack.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/timer.h"

namespace {
using namespace hdrslam;

struct StackSpec {
  std::string name;
  CameraResponseModel model;
  StackSimulationOptions simulation;
};

std::vector<StackSpec> ReadConfig(const std::string& path, int& lo, int& hi) {
  cv::FileStorage fs(path, cv::FileStorage::READ);
  if (!fs.isOpened()) throw Error(path + ": cannot open benchmark config");
  // FileStorage reads a missing key as 0: insist on every key, so a typo cannot silently change the benchmark.
  for (const char* key : {"width", "height", "num_exposures", "min_exposure_ms", "max_exposure_ms", "min_irradiance",
                          "max_irradiance", "tint", "error_levels", "stacks"})
    if (fs[key].empty()) throw Error(path + ": missing key '" + key + "'");
  for (const auto& node : fs["stacks"])
    for (const char* key : {"name", "shape", "a", "b", "c", "knee", "mid_grey_electrons", "read_noise_electrons", "seed"})
      if (node[key].empty()) throw Error(path + ": a stack lacks key '" + key + "'");
  StackSimulationOptions base;
  base.width = static_cast<int>(fs["width"]);
  base.height = static_cast<int>(fs["height"]);
  base.num_exposures = static_cast<int>(fs["num_exposures"]);
  base.min_exposure_ms = static_cast<double>(fs["min_exposure_ms"]);
  base.max_exposure_ms = static_cast<double>(fs["max_exposure_ms"]);
  base.min_irradiance = static_cast<double>(fs["min_irradiance"]);
  base.max_irradiance = static_cast<double>(fs["max_irradiance"]);
  base.tint = static_cast<double>(fs["tint"]);
  lo = static_cast<int>(fs["error_levels"][0]);
  hi = static_cast<int>(fs["error_levels"][1]);
  std::vector<StackSpec> specs;
  for (const auto& node : fs["stacks"]) {
    StackSpec spec;
    spec.name = static_cast<std::string>(node["name"]);
    const ResponseShape shape = ResponseShapeFromString(static_cast<std::string>(node["shape"]));
    for (int c = 0; c < 3; ++c) {
      ResponseCurve& curve = spec.model.channels[c];
      curve.shape = shape;
      curve.a = static_cast<double>(node["a"][c]);
      curve.b = static_cast<double>(node["b"][c]);
      curve.c = static_cast<double>(node["c"][c]);
      curve.knee = static_cast<double>(node["knee"][c]);
    }
    spec.simulation = base;
    spec.simulation.mid_grey_electrons = static_cast<double>(node["mid_grey_electrons"]);
    spec.simulation.read_noise_electrons = static_cast<double>(node["read_noise_electrons"]);
    spec.simulation.seed = static_cast<std::uint64_t>(static_cast<int>(node["seed"]));
    specs.push_back(spec);
  }
  return specs;
}

// OpenCV's 256x1 CV_32FC3 response (BGR) as an RGB table.
InverseResponse::Table FromOpenCv(const cv::Mat& response) {
  InverseResponse::Table table{};
  for (int i = 0; i < 256; ++i) {
    const cv::Vec3f bgr = response.at<cv::Vec3f>(i);
    for (int c = 0; c < 3; ++c) table[c][i] = bgr[2 - c];
  }
  return table;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "calib_data/bench/crf_bench.yaml";
  int runs = 5;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--quick")) runs = 1;
    else config = argv[i];
  }
  ConfigureLogging(-1);
  try {
    int lo = 5, hi = 250;
    const auto specs = ReadConfig(config, lo, hi);
    std::printf("CRF benchmark: %s, max error over levels %d..%d after per-channel scale fit (%% of range), "
                "wall time median of %d run(s)\n\n",
                config.c_str(), lo, hi, runs);
    std::printf("%-14s %-10s %9s %9s %9s %9s %10s %8s\n", "stack", "method", "max R %", "max G %", "max B %",
                "worst %", "time s", "vs ours");
    bool all_pass = true, all_best = true;
    for (const StackSpec& spec : specs) {
      const SimulatedStack stack = SimulateExposureStack(spec.model, spec.simulation);
      const InverseResponse truth = spec.model.ToInverseResponse();

      CrfCalibrationOptions options;
      std::vector<double> times;
      CrfCalibrationResult ours;
      for (int r = 0; r < runs; ++r) {
        Timer timer;
        ours = CalibrateCrf(stack.images, stack.exposures_ms, options);
        times.push_back(timer.ElapsedSeconds());
      }
      const double our_time = Median(times);
      const CrfError our_error = CompareInverseResponse(ours.response.table(), truth.table(), lo, hi);

      std::vector<cv::Mat> bgr(stack.images.size());
      for (std::size_t k = 0; k < bgr.size(); ++k) cv::cvtColor(stack.images[k], bgr[k], cv::COLOR_RGB2BGR);
      std::vector<float> seconds;
      for (double t : stack.exposures_ms) seconds.push_back(static_cast<float>(t / 1000.0));

      struct Row {
        const char* name;
        CrfError error;
        double time;
      };
      std::vector<Row> rows{{"hdrslam", our_error, our_time}};
      for (const char* method : {"debevec", "robertson"}) {
        cv::Ptr<cv::CalibrateCRF> calibrate = !std::strcmp(method, "debevec")
                                                  ? cv::Ptr<cv::CalibrateCRF>(cv::createCalibrateDebevec())
                                                  : cv::Ptr<cv::CalibrateCRF>(cv::createCalibrateRobertson());
        cv::Mat response;
        std::vector<double> method_times;
        for (int r = 0; r < runs; ++r) {
          Timer timer;
          calibrate->process(bgr, response, seconds);
          method_times.push_back(timer.ElapsedSeconds());
        }
        rows.push_back({method, CompareInverseResponse(FromOpenCv(response), truth.table(), lo, hi),
                        Median(method_times)});
      }
      for (const Row& row : rows) {
        std::printf("%-14s %-10s %9.3f %9.3f %9.3f %9.3f %10.3f %7.2fx\n", spec.name.c_str(), row.name,
                    100 * row.error.max_relative[0], 100 * row.error.max_relative[1],
                    100 * row.error.max_relative[2], 100 * row.error.worst(), row.time, row.time / our_time);
        if (row.name != rows[0].name && row.error.worst() <= our_error.worst()) all_best = false;
      }
      std::printf("%-14s %-10s samples: %d pixels, levels [%d, %d], residual RMS %.4f %.4f %.4f\n\n",
                  spec.name.c_str(), "", ours.num_pixels, ours.response.valid_min(), ours.response.valid_max(),
                  ours.residual_rms[0], ours.residual_rms[1], ours.residual_rms[2]);
      if (our_error.worst() > 0.005) all_pass = false;
    }
    std::printf("quality bar (max error <= 0.5%% of range on every stack): %s\n", all_pass ? "MET" : "NOT MET");
    std::printf("smallest error of the three on every stack: %s\n", all_best ? "YES" : "NO");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crf_bench: %s\n", e.what());
    return 1;
  }
}
