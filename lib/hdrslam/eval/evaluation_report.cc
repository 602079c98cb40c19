// hdrslam-evaluate's reports: each evaluation as a table, a JSON document and PNG plots. Rows with nothing to
// measure print "n/a" and are null in the JSON.
#include "hdrslam/eval/evaluation_report.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/text_table.h"
#include "hdrslam/radiometry/crf_calibration.h"
#include "hdrslam/util/heatmap.h"
#include "hdrslam/util/plot.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

constexpr const char* kChannels[3] = {"R", "G", "B"};
constexpr int kBins = 40;

std::string Number(double value, int decimals = 4) { return fmt::format("{:.{}f}", value, decimals); }

// Statistics of no errors are "n/a" cells, not zeros.
std::vector<std::string> StatisticsCells(const ErrorStatistics& s, double unit, int decimals) {
  if (s.count == 0) return std::vector<std::string>(4, kNotAvailableCell);
  return {Number(s.rmse * unit, decimals), Number(s.mean * unit, decimals), Number(s.median * unit, decimals),
          Number(s.max * unit, decimals)};
}

// A radiance error's statistics as JSON: null (and no channel scale) where nothing was measured.
nlohmann::json RadianceJson(const RadianceErrorResult& r, bool measured) {
  nlohmann::json json = r.ToJson();
  if (!measured)
    for (const char* key : {"median", "p90", "mean", "channel_scale"})
      if (json.contains(key)) json[key] = nullptr;
  return json;
}

}  // namespace

std::string PercentCell(double fraction, int decimals) { return fmt::format("{:.{}f}%", 100.0 * fraction, decimals); }

// The x range ends at the 99th percentile, so that a few outliers do not squeeze the rest into one bin; the
// values beyond it fall into the last bin.
cv::Mat ReportHistogram(const std::string& title, const std::string& x_label, const std::vector<double>& values) {
  std::vector<double> finite;
  for (double v : values)
    if (std::isfinite(v)) finite.push_back(v);
  const double top = finite.empty() ? 0.0 : Percentile(std::move(finite), 99.0);
  PlotPanel panel{title, x_label + " (last bin: the 1% beyond)", "fraction", false,
                  {HistogramSeries(values, kBins, top, "", cv::Scalar(30, 90, 200))}};
  return RenderPlot({panel});
}


EvaluationReport AteReport(const TrajectoryMetrics& m, const std::vector<StampedPose>& estimate,
                           const std::vector<StampedPose>& truth, const TrajectoryMetricsOptions& options) {
  EvaluationReport report;
  report.table = fmt::format("{} of {} estimated poses associated with {} true (max difference {:g} s); rigid "
                             "alignment (Horn), no scale\n",
                             m.num_associated, m.num_estimated, m.num_truth, options.max_time_difference_s);
  std::vector<std::string> row = {"ATE [m]"};
  for (const std::string& cell : StatisticsCells(m.ate_m, 1.0, 5)) row.push_back(cell);
  row.push_back(std::to_string(m.ate_m.count));
  report.table += FormatTextTable({"", "rmse", "mean", "median", "max", "poses"}, {row});
  report.json = m.ToJson();
  report.json["max_time_difference_s"] = options.max_time_difference_s;
  report.json["time_offset_s"] = options.time_offset_s;

  // Top view: the true path and the aligned estimate, on the two world axes along which the truth moves most.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), square = Eigen::Vector3d::Zero();
  for (const StampedPose& p : truth) mean += p.world_from_camera.translation();
  mean /= std::max<std::size_t>(1, truth.size());
  for (const StampedPose& p : truth) square += (p.world_from_camera.translation() - mean).cwiseAbs2();
  int drop = 0;
  square.minCoeff(&drop);
  const int a = drop == 0 ? 1 : 0, b = drop == 2 ? 1 : 2;
  const char* axes = "xyz";
  PlotSeries true_path{"ground truth", {}, {}, cv::Scalar(20, 20, 20), false, 2};
  PlotSeries aligned{"estimate (aligned)", {}, {}, cv::Scalar(220, 40, 40), false, 2};
  for (const StampedPose& p : truth) {
    true_path.x.push_back(p.world_from_camera.translation()[a]);
    true_path.y.push_back(p.world_from_camera.translation()[b]);
  }
  for (const auto& match : m.matches) {
    const Eigen::Vector3d q = m.truth_from_estimate * estimate[match.first].world_from_camera.translation();
    aligned.x.push_back(q[a]);
    aligned.y.push_back(q[b]);
  }
  PlotPanel top{"trajectory, top view", fmt::format("{} [m]", axes[a]), fmt::format("{} [m]", axes[b]), false,
                {true_path, aligned}};
  report.plots.emplace_back("ate_trajectory.png", RenderPlot({top}));
  std::vector<double> mm;
  for (double e : m.ate_errors_m) mm.push_back(1e3 * e);
  report.plots.emplace_back("ate_histogram.png", ReportHistogram("ATE per pose", "error [mm]", mm));
  return report;
}

EvaluationReport RpeReport(const std::vector<std::pair<RpeDelta, TrajectoryMetrics>>& metrics,
                           const TrajectoryMetricsOptions& options) {
  EvaluationReport report;
  const TrajectoryMetrics& first = metrics.front().second;
  report.table = fmt::format("{} of {} estimated poses associated with {} true (max difference {:g} s)\n",
                             first.num_associated, first.num_estimated, first.num_truth,
                             options.max_time_difference_s);
  std::vector<std::vector<std::string>> rows;
  report.json["max_time_difference_s"] = options.max_time_difference_s;
  report.json["associated"] = first.num_associated;
  PlotPanel translation{"RPE translation", "error [mm]", "fraction", false, {}};
  PlotPanel rotation{"RPE rotation", "error [deg]", "fraction", false, {}};
  for (std::size_t k = 0; k < metrics.size(); ++k) {
    const auto& [delta, m] = metrics[k];
    std::vector<std::string> row = {delta.ToString(), std::to_string(m.rpe_m.count)};
    for (const std::string& cell : StatisticsCells(m.rpe_m, 1.0, 5)) row.push_back(cell);
    for (const std::string& cell : StatisticsCells(m.rpe_deg, 1.0, 3)) row.push_back(cell);
    rows.push_back(row);
    report.json["deltas"].push_back({{"delta", delta.value},
                                     {"unit", delta.seconds ? "s" : "frames"},
                                     {"pairs", m.rpe_m.count},
                                     {"translation_m", m.rpe_m.count ? m.rpe_m.ToJson() : nlohmann::json(nullptr)},
                                     {"rotation_deg", m.rpe_deg.count ? m.rpe_deg.ToJson() : nlohmann::json(nullptr)}});
    std::vector<double> mm;
    for (double e : m.rpe_errors_m) mm.push_back(1e3 * e);
    const cv::Scalar colour = ChannelColour(static_cast<int>(k % 3));
    translation.series.push_back(HistogramSeries(mm, kBins, 0.0, delta.ToString(), colour));
    rotation.series.push_back(HistogramSeries(m.rpe_errors_deg, kBins, 0.0, delta.ToString(), colour));
  }
  report.table += FormatTextTable({"delta", "pairs", "t rmse [m]", "t mean", "t median", "t max", "r rmse [deg]",
                                   "r mean", "r median", "r max"},
                                  rows);
  report.plots.emplace_back("rpe_histogram.png", RenderPlot({translation, rotation}));
  return report;
}

EvaluationReport ColourReport(const ModelEvaluation& e) {
  EvaluationReport report;
  auto na = [&](const std::string& value) { return e.has_seen_surface ? value : std::string("n/a (no poses)"); };
  const bool measured = RadianceMeasured(e.radiance), measured_global = RadianceMeasured(e.radiance_global);
  auto measured_or_na = [](bool ok, const std::string& value) { return ok ? value : std::string(kNotAvailableCell); };
  const auto& s = e.radiance.channel_scale;
  std::vector<std::vector<std::string>> rows = {
      {"surfels", fmt::format("{} ({} valid, {} under-, {} overexposed)", e.surfels, e.valid, e.underexposed,
                              e.overexposed)},
      {"never valid (always under- or overexposed)", PercentCell(e.never_valid_fraction)},
      {"radiance error median / p90",
       measured_or_na(measured, PercentCell(e.radiance.median) + " / " + PercentCell(e.radiance.p90))},
      {"  per-channel scales R G B", measured_or_na(measured, fmt::format("{:.4g} {:.4g} {:.4g}", s.x(), s.y(), s.z()))},
      {"  evaluated / no surface / black",
       fmt::format("{} / {} / {}", e.radiance.evaluated, e.radiance.no_surface, e.radiance.black)},
      {"radiance error, one global scale",
       measured_or_na(measured_global, PercentCell(e.radiance_global.median) + " / " + PercentCell(e.radiance_global.p90) +
                                           fmt::format(" (scale {:.4g})", e.radiance_global.channel_scale.x()))},
      {"valid-colour completeness", na(PercentCell(e.colour_completeness.completeness) +
                                       fmt::format(" of {:.3f} m^2", e.colour_completeness.seen_area_m2))},
      {"geometric completeness", na(PercentCell(e.geometry_completeness.completeness))},
      {"surface distance rmse / median / p90",
       fmt::format("{:.2f} / {:.2f} / {:.2f} mm", 1e3 * e.surface_distance_m.rmse, 1e3 * e.surface_distance_m.median,
                   1e3 * e.surface_distance_p90_m)},
      {"  mean / max, outliers", fmt::format("{:.2f} / {:.2f} mm, {}", 1e3 * e.surface_distance_m.mean,
                                             1e3 * e.surface_distance_m.max, e.surface_outliers)},
  };
  report.table = FormatTextTable({"metric", "value"}, rows);
  std::vector<std::vector<std::string>> classes;
  for (const RadianceClassResult& c : e.classes)
    classes.push_back({c.name,
                       std::isfinite(c.max_luminance) ? fmt::format("[{:.4g}, {:.4g})", c.min_luminance, c.max_luminance)
                                                      : fmt::format(">= {:.4g}", c.min_luminance),
                       na(Number(c.seen_area_m2, 3)), na(PercentCell(c.completeness)), std::to_string(c.radiance.evaluated),
                       measured_or_na(c.radiance.evaluated > 0, PercentCell(c.radiance.median)),
                       measured_or_na(c.radiance.evaluated > 0, PercentCell(c.radiance.p90))});
  report.table += "\nby true luminance (terciles of the " + e.class_basis + ")\n" +
                  FormatTextTable({"class", "luminance", "seen m^2", "completeness", "surfels", "median err", "p90 err"},
                                  classes);
  report.json = e.ToJson();
  report.json["radiance_error"] = RadianceJson(e.radiance, measured);
  report.json["radiance_error_global_scale"] = RadianceJson(e.radiance_global, measured_global);
  for (std::size_t c = 0; c < e.classes.size(); ++c)
    report.json["classes"][c]["radiance_error"] =
        RadianceJson(e.classes[c].radiance, e.classes[c].radiance.evaluated > 0);
  std::vector<double> errors(e.radiance.errors.begin(), e.radiance.errors.end());
  for (double& v : errors) v *= 100.0;
  report.plots.emplace_back("colour_error_histogram.png",
                            ReportHistogram("relative radiance error of valid surfels", "error [%]", errors));
  std::vector<double> mm;
  for (float d : e.surface_distances_m) mm.push_back(1e3 * d);
  report.plots.emplace_back("surface_distance_histogram.png",
                            ReportHistogram("distance of surfels to the true surface", "distance [mm]", mm));
  return report;
}

EvaluationReport CrfReport(const CrfError& error, const InverseResponse& candidate, const InverseResponse& truth,
                           const std::string& truth_label) {
  EvaluationReport report;
  report.table = fmt::format("levels {}..{} (valid in both), per-channel scale fitted; errors relative to the true "
                             "range U(hi) - U(lo)\n",
                             error.lo, error.hi);
  std::vector<std::vector<std::string>> rows;
  for (int c = 0; c < 3; ++c)
    rows.push_back({kChannels[c], fmt::format("{:.5g}", error.scale[c]), PercentCell(error.max_relative[c], 3),
                    PercentCell(error.rms_relative[c], 3)});
  report.table += FormatTextTable({"channel", "scale", "max error", "rms error"}, rows);
  report.json = error.ToJson();
  report.plots.emplace_back("crf.png", RenderResponsePlot(candidate, &truth, truth_label));
  return report;
}

EvaluationReport VignettingReport(const VignettingError& error) {
  EvaluationReport report;
  report.table = fmt::format("{}x{} pixels, no scale fitted (maps are normalised to maximum 1)\n", error.width,
                             error.height);
  std::vector<std::vector<std::string>> rows;
  for (int c = 0; c < 3; ++c)
    rows.push_back({kChannels[c], PercentCell(error.rms_relative[c], 3), PercentCell(error.max_relative[c], 3),
                    Number(error.rms_absolute[c], 5)});
  report.table += FormatTextTable({"channel", "rms relative", "max relative", "rms absolute"}, rows);
  report.json = error.ToJson();
  std::vector<cv::Mat> channels;
  cv::split(error.relative * 100.0, channels);
  HeatmapOptions heatmap;
  heatmap.title = "vignetting error, candidate / truth - 1 [%]";
  report.plots.emplace_back("vignetting_error.png", RenderHeatmap(channels, {"R", "G", "B"}, heatmap));
  return report;
}

}  // namespace hdrslam
