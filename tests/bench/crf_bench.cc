// CRF calibration benchmark (issue 21, item 3). For each synthetic stack of calib_data/bench/crf_bench.yaml
// (>= 30 response curves): hdrslam's Ceres fit vs OpenCV's CalibrateDebevec and CalibrateRobertson (their
// defaults) on the same images: max error over levels 5..250 after a per-channel scale fit (% of range), the
// goal's verdict per curve (max error <= max(0.5 x Robertson's, 0.1%), <= 0.5%, and never worse than
// Robertson's), and wall time (median of N runs, images preloaded). Beside ours (the library's default fit) the
// fit as it was before issue 21's sparse-level work ("before": the usual prior everywhere, an overexposed channel
// masking the others at every level, no continuation above a channel's highest observed level), on the same
// images in the same run.
// Usage: crf_bench [CONFIG.yaml] [--runs N] [--quick] [--only SUBSTRING] [--folds N] [--smoothness W]
// [--per-level] [--with admit|extend|bound]... [--verbose]; --folds N adds the opt-in polynomial model to ours (N-fold cross-validation);
// --per-level prints per channel the valid range, the highest observed level and the five worst levels;
// --with adds an opt-in to ours (admit: cross-saturated observations at sparse levels; extend: the continuation
// above the highest observed level; bound: the cross-validated prior bound).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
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
  bool quick = false;  // in the --quick subset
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
    spec.quick = !node["quick"].empty() && static_cast<int>(node["quick"]) != 0;
    for (const auto& t : node["exposures_ms"]) spec.simulation.exposures_ms.push_back(static_cast<double>(t));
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

// The fraction of a channel's observations (pass-2 counts) on its top 30 valid levels: < 1% is a sparse shoulder.
double TopLevelsFraction(const CrfCalibrationResult& result, int c) {
  const auto& counts = result.samples_per_level[c];
  const double total = std::accumulate(counts.begin(), counts.end(), 0.0);
  const int hi = result.response.valid_max();
  const double top = std::accumulate(counts.begin() + std::max(0, hi - 29), counts.begin() + hi + 1, 0.0);
  return total > 0 ? top / total : 0.0;
}

// Where a fit goes wrong: per channel the valid range, and the five levels of largest error (% of range after
// the per-channel scale fit, as CompareInverseResponse measures it) with the observations the fit had there.
void PrintWorstLevels(const CrfCalibrationResult& fit, const CrfError& error, const InverseResponse& truth) {
  for (int c = 0; c < 3; ++c) {
    const auto& ours = fit.response.channel(c);
    const auto& true_curve = truth.channel(c);
    const double range = true_curve[error.hi] - true_curve[error.lo];
    std::vector<std::pair<double, int>> levels;
    for (int z = error.lo; z <= error.hi; ++z)
      levels.push_back({std::abs(error.scale[c] * ours[z] - true_curve[z]) / range, z});
    std::sort(levels.rbegin(), levels.rend());
    std::printf("    %c: valid [%d, %d], observed up to %d (%d cross-saturated observations admitted), worst levels:",
                "RGB"[c], fit.response.valid_min(), fit.response.valid_max(), fit.sparse_model[c].observed_max,
                fit.cross_saturated_admitted[c]);
    for (int k = 0; k < 5 && k < static_cast<int>(levels.size()); ++k) {
      const int z = levels[k].second;
      const auto& counts = fit.samples_per_level[c];
      std::printf(" %d (%.2f%%, n=%d)", z, 100.0 * levels[k].first, z < static_cast<int>(counts.size()) ? counts[z] : -1);
    }
    std::printf("\n");
  }
}

// The goal for one curve (errors as fractions of range).
bool MeetsGoal(double ours, double robertson) {
  return ours <= std::max(0.5 * robertson, 0.001) && ours <= 0.005 && ours <= robertson;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "calib_data/bench/crf_bench.yaml", only;
  int runs = 1;
  bool quick = false;
  int verbosity = -1;
  double smoothness = CrfCalibrationOptions().smoothness;
  bool per_level = false;  // after each curve, the levels where ours is furthest from the truth
  std::vector<std::string> with;     // opt-in parts added to ours
  int folds = 0;  // "ours": the opt-in polynomial model's cross-validation folds (0 = off, the library default)
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) runs = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--quick")) quick = true;
    else if (!std::strcmp(argv[i], "--verbose")) verbosity = 1;
    else if (!std::strcmp(argv[i], "--smoothness") && i + 1 < argc) smoothness = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--folds") && i + 1 < argc) folds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--per-level")) per_level = true;
    else if (!std::strcmp(argv[i], "--with") && i + 1 < argc) with.push_back(argv[++i]);
    else config = argv[i];
  }
  ConfigureLogging(verbosity);
  try {
    int lo = 5, hi = 250;
    const auto specs = ReadConfig(config, lo, hi);
    std::printf("CRF benchmark: %s, max error over levels %d..%d after per-channel scale fit (%% of range), "
                "wall time median of %d run(s)%s\n",
                config.c_str(), lo, hi, runs, quick ? ", --quick subset" : "");
    std::printf("goal per curve: ours <= max(0.5 x Robertson, 0.1%%), <= 0.5%%, and <= Robertson; before: the "
                "default fit before issue 21's sparse-level work (usual prior everywhere, an overexposed channel "
                "masks the pixel's others at every level, no continuation above a channel's highest observed "
                "level); times in s\n");
    std::printf("ours: the library's default fit%s\n",
                folds > 0 ? fmt::format(", plus the polynomial model with {}-fold cross-validation", folds).c_str()
                          : "");
    for (const std::string& part : with) std::printf("ours with the opt-in: %s\n", part.c_str());
    std::printf("top30: the sparsest channel's share of observations on its top 30 valid levels; bound: per channel "
                "(R/G/B) the prior's bound at sparse levels chosen on held-out pixels (0 = the usual prior, - = not "
                "cross-validated); cont: levels above the channel's highest observation continued by a polynomial "
                "(its order)\n\n");
    std::printf("%-22s %6s %6s %6s %7s %7s %7s %7s %4s  %5s %5s %5s %5s  %-6s %-14s %s\n", "stack", "R %", "G %",
                "B %", "ours %", "before%", "debev %", "rober %", "goal", "ours", "befor", "deb", "rob", "top30",
                "bound", "cont (order)");
    int tried = 0, met = 0, met_prior = 0;
    double worst = -1.0, worst_robertson = 0.0, worst_before = -1.0;
    std::vector<std::string> regressed;  // ours worse than before by more than 0.02% of range
    std::string worst_name;
    std::vector<std::string> missed;
    for (const StackSpec& spec : specs) {
      if ((quick && !spec.quick) || (!only.empty() && spec.name.find(only) == std::string::npos)) continue;
      const SimulatedStack stack = SimulateExposureStack(spec.model, spec.simulation);
      const InverseResponse truth = spec.model.ToInverseResponse();

      // One fit, repeated `runs` times: the result and the median wall time.
      const auto calibrate = [&](const CrfCalibrationOptions& options, double& seconds) {
        std::vector<double> times;
        CrfCalibrationResult result;
        for (int r = 0; r < runs; ++r) {
          Timer timer;
          result = CalibrateCrf(stack.images, stack.exposures_ms, options);
          times.push_back(timer.ElapsedSeconds());
        }
        seconds = Median(times);
        return result;
      };
      CrfCalibrationOptions options;
      options.smoothness = smoothness;
      options.cross_validation_folds = folds;
      for (const std::string& part : with) {
        if (part == "extend") options.extend_unobserved_levels = true;
        else if (part == "bound") options.prior_cross_validation_folds = 3;
        else if (part == "admit") options.admit_cross_saturated = true;
        else throw Error("--with " + part + ": expected admit, extend or bound");
      }
      double our_time = 0.0, prior_time = 0.0;
      const CrfCalibrationResult ours = calibrate(options, our_time);
      const CrfError our_error = CompareInverseResponse(ours.response.table(), truth.table(), lo, hi);
      // The baseline beside it: the default fit before issue 21's sparse-level work.
      CrfCalibrationOptions prior_only = options;
      prior_only.cross_validation_folds = 0;
      prior_only.prior_cross_validation_folds = 0;
      prior_only.extend_unobserved_levels = false;
      prior_only.admit_cross_saturated = false;
      const CrfCalibrationResult baseline = calibrate(prior_only, prior_time);
      const double baseline_error = CompareInverseResponse(baseline.response.table(), truth.table(), lo, hi).worst();

      std::vector<cv::Mat> bgr(stack.images.size());
      for (std::size_t k = 0; k < bgr.size(); ++k) cv::cvtColor(stack.images[k], bgr[k], cv::COLOR_RGB2BGR);
      std::vector<float> seconds;
      for (double t : stack.exposures_ms) seconds.push_back(static_cast<float>(t / 1000.0));
      std::array<double, 2> opencv_error{}, opencv_time{};
      for (int m = 0; m < 2; ++m) {
        cv::Ptr<cv::CalibrateCRF> calibrate = m == 0 ? cv::Ptr<cv::CalibrateCRF>(cv::createCalibrateDebevec())
                                                     : cv::Ptr<cv::CalibrateCRF>(cv::createCalibrateRobertson());
        cv::Mat response;
        std::vector<double> method_times;
        for (int r = 0; r < runs; ++r) {
          Timer timer;
          calibrate->process(bgr, response, seconds);
          method_times.push_back(timer.ElapsedSeconds());
        }
        opencv_error[m] = CompareInverseResponse(FromOpenCv(response), truth.table(), lo, hi).worst();
        opencv_time[m] = Median(method_times);
      }
      const bool goal = MeetsGoal(our_error.worst(), opencv_error[1]);
      ++tried;
      met += goal ? 1 : 0;
      met_prior += MeetsGoal(baseline_error, opencv_error[1]) ? 1 : 0;
      if (!goal) missed.push_back(spec.name);
      worst_before = std::max(worst_before, baseline_error);
      if (our_error.worst() > baseline_error + 0.0002) regressed.push_back(spec.name);
      if (our_error.worst() > worst) worst = our_error.worst(), worst_name = spec.name, worst_robertson = opencv_error[1];
      const double top30 = std::min({TopLevelsFraction(ours, 0), TopLevelsFraction(ours, 1), TopLevelsFraction(ours, 2)});
      std::string bound, continued;
      for (int c = 0; c < 3; ++c) {
        const SparseLevelModel& m = ours.sparse_model[c];
        bound += (c ? "/" : "") + (m.prior_held_out_pixels > 0 ? fmt::format("{:g}", m.prior_ratio) : "-");
        continued += fmt::format("{}{}", c ? "/" : "", m.extrapolation_order > 0 ? ours.response.valid_max() - m.observed_max : 0);
      }
      continued += fmt::format(" ({}/{}/{})", ours.sparse_model[0].extrapolation_order,
                               ours.sparse_model[1].extrapolation_order, ours.sparse_model[2].extrapolation_order);
      if (folds > 0)
        continued += fmt::format(" polynomial {}/{}/{}", ours.sparse_model[0].order, ours.sparse_model[1].order,
                                 ours.sparse_model[2].order);
      std::printf("%-22s %6.3f %6.3f %6.3f %7.3f %7.3f %7.3f %7.3f %4s  %5.2f %5.2f %5.2f %5.2f  %5.2f%% %-14s %s%s\n",
                  spec.name.c_str(), 100 * our_error.max_relative[0], 100 * our_error.max_relative[1],
                  100 * our_error.max_relative[2], 100 * our_error.worst(), 100 * baseline_error,
                  100 * opencv_error[0], 100 * opencv_error[1], goal ? "MET" : "no", our_time,
                  prior_time, opencv_time[0], opencv_time[1], 100 * top30, bound.c_str(), continued.c_str(),
                  ours.ok ? "" : "  (fit failed)");
      if (per_level) PrintWorstLevels(ours, our_error, truth);
      std::fflush(stdout);
    }
    if (tried == 0) throw Error("no stack matches the selection");
    std::printf("\nworst case (ours): %s, %.3f%% of range (Robertson %.3f%%)\n", worst_name.c_str(), 100 * worst,
                100 * worst_robertson);
    std::printf("worst case before: %.3f%% of range\n", 100 * worst_before);
    std::printf("ours worse than before by more than 0.02%% of range on %zu curve(s)%s", regressed.size(),
                regressed.empty() ? "\n" : ": ");
    for (std::size_t i = 0; i < regressed.size(); ++i)
      std::printf("%s%s", regressed[i].c_str(), i + 1 < regressed.size() ? ", " : "\n");
    std::printf("goal met on %d of %d curves (before: %d)%s", met, tried, met_prior,
                missed.empty() ? "\n" : "; not met: ");
    for (std::size_t i = 0; i < missed.size(); ++i)
      std::printf("%s%s", missed[i].c_str(), i + 1 < missed.size() ? ", " : "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "crf_bench: %s\n", e.what());
    return 1;
  }
}
