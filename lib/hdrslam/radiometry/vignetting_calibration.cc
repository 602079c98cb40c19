#include "hdrslam/radiometry/vignetting_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/radiometry/vignetting_costs.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

constexpr float kInvalid = -1.0f;

// U_c(level) for valid levels, kInvalid for under- and overexposed ones (excluded everywhere).
using LinearTable = std::array<std::array<float, 256>, 3>;
LinearTable MakeLinearTable(const InverseResponse& crf) {
  LinearTable table{};
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < 256; ++i)
      table[c][i] = crf.IsValidLevel(i) && crf(c, i) > 0.0 ? static_cast<float>(crf(c, i)) : kInvalid;
  return table;
}

// Normalised image coordinates of the flat-field model: [-0.5, 0.5] along the longer side.
struct NormalisedCoords {
  double cx, cy, inv_side;
  NormalisedCoords(int width, int height)
      : cx(0.5 * (width - 1)), cy(0.5 * (height - 1)), inv_side(1.0 / std::max(width, height)) {}
  double x(double px) const { return (px - cx) * inv_side; }
  double y(double py) const { return (py - cy) * inv_side; }
};

double Median(std::vector<double>& values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), mid, values.end());
  double m = *mid;
  if (values.size() % 2 == 0) m = 0.5 * (m + *std::max_element(values.begin(), mid));
  return m;
}

// Mean after dropping `trim` of the values at each end.
double TrimmedMean(std::vector<double>& values, double trim) {
  std::sort(values.begin(), values.end());
  const std::size_t drop = static_cast<std::size_t>(trim * values.size());
  double sum = 0.0;
  for (std::size_t i = drop; i < values.size() - drop; ++i) sum += values[i];
  return sum / static_cast<double>(values.size() - 2 * drop);
}

// Robust location of `values` (ratios near m): median, then Cauchy IRLS with scale `scale` (relative).
double IrlsMean(std::vector<double>& values, double median, double scale, int iterations) {
  double m = median;
  for (int it = 0; it < iterations; ++it) {
    double sw = 0.0, swv = 0.0;
    for (double v : values) {
      const double r = (v - m) / (m * scale);
      const double w = 1.0 / (1.0 + r * r);
      sw += w;
      swv += w * v;
    }
    if (sw <= 0.0) break;
    m = swv / sw;
  }
  return m;
}

// Fills pixels of `plane` where `valid` is 0 with the mean of valid 4-neighbours, growing inwards.
void FillHoles(cv::Mat& plane, cv::Mat& valid) {
  for (int pass = 0; pass < plane.rows + plane.cols; ++pass) {
    cv::Mat next_valid = valid.clone();
    int remaining = 0;
    for (int y = 0; y < plane.rows; ++y)
      for (int x = 0; x < plane.cols; ++x) {
        if (valid.at<uchar>(y, x)) continue;
        double sum = 0.0;
        int n = 0;
        const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
        for (int i = 0; i < 4; ++i) {
          const int xx = x + dx[i], yy = y + dy[i];
          if (xx < 0 || yy < 0 || xx >= plane.cols || yy >= plane.rows || !valid.at<uchar>(yy, xx)) continue;
          sum += plane.at<float>(yy, xx);
          ++n;
        }
        if (n > 0) {
          plane.at<float>(y, x) = static_cast<float>(sum / n);
          next_valid.at<uchar>(y, x) = 1;
        } else {
          ++remaining;
        }
      }
    valid = next_valid;
    if (remaining == 0) return;
  }
}

// Divides each channel by the maximum of its lightly smoothed copy (so single noisy pixels do not set the
// scale) and clamps to (0, 1].
cv::Mat NormalizeMap(const std::vector<cv::Mat>& planes, double sigma_px) {
  std::vector<cv::Mat> out(3);
  for (int c = 0; c < 3; ++c) {
    cv::Mat smoothed;
    if (sigma_px > 0.0)
      cv::GaussianBlur(planes[c], smoothed, cv::Size(), sigma_px, sigma_px, cv::BORDER_REPLICATE);
    else
      smoothed = planes[c];
    double max_value = 0.0;
    cv::minMaxLoc(smoothed, nullptr, &max_value);
    HDRSLAM_CHECK(max_value > 0.0 && std::isfinite(max_value), "vignetting fit produced no positive values");
    out[c] = planes[c] / max_value;
    cv::max(out[c], VignettingMap::kMinFactor, out[c]);
    cv::min(out[c], 1.0f, out[c]);
  }
  cv::Mat map;
  cv::merge(out, map);
  return map;
}

void Summarise(const cv::Mat& map, std::array<ChannelSummary, 3>& channels) {
  std::vector<cv::Mat> planes;
  cv::split(map, planes);
  for (int c = 0; c < 3; ++c) {
    cv::minMaxLoc(planes[c], &channels[c].min, &channels[c].max);
    const int w = map.cols - 1, h = map.rows - 1;
    channels[c].corner_mean = 0.25 * (planes[c].at<float>(0, 0) + planes[c].at<float>(0, w) +
                                      planes[c].at<float>(h, 0) + planes[c].at<float>(h, w));
  }
}

void FitRadialModels(const cv::Mat& map, const RadialModelOptions& options, std::array<ChannelSummary, 3>& channels) {
  if (!options.enabled) return;
  std::vector<cv::Mat> planes;
  cv::split(map, planes);
  for (int c = 0; c < 3; ++c) channels[c].radial = FitRadialModel(planes[c], options);
}

double ResidualRms(ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& ids, double sigma) {
  if (ids.empty()) return 0.0;
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.residual_blocks = ids;
  evaluate.apply_loss_function = false;
  std::vector<double> residuals;
  problem.Evaluate(evaluate, nullptr, &residuals, nullptr, nullptr);
  double sum = 0.0;
  for (double r : residuals) sum += r * r;
  return sigma * std::sqrt(sum / residuals.size());
}

void CheckFrameSizes(const std::vector<cv::Size>& sizes, const std::vector<std::string>& sources) {
  for (std::size_t k = 1; k < sizes.size(); ++k)
    HDRSLAM_CHECK(sizes[k] == sizes[0], "{}: image size {}x{} differs from {}x{} of {}", sources[k], sizes[k].width,
                  sizes[k].height, sizes[0].width, sizes[0].height, sources[0]);
}

std::string StackLocation(const ExposureStack& stack, const StackImage& image) {
  return image.line > 0 ? FormatLocation(stack.source, image.line, image.path.string()) : image.path.string();
}

}  // namespace

// ------------------------------------------------------------------------------------------------ options
ceres::Solver::Options FlatFieldCalibrationOptions::DefaultSolverOptions() {
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_SCHUR;
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-6;
  // One thread: Ceres sums residual blocks per thread in whatever order the threads claim them, so more
  // threads change the fit in its last bits from run to run (docs/hardening.md, "Determinism").
  solver.num_threads = 1;
  solver.logging_type = ceres::SILENT;
  return solver;
}

bool RadialModelOptions::Check() const {
  HDRSLAM_CHECK(sample_step_px >= 1, "RadialModelOptions.sample_step_px = {} must be >= 1", sample_step_px);
  return true;
}

bool FlatFieldCalibrationOptions::Check() const {
  HDRSLAM_CHECK(cell_size_px >= 1 && cell_size_px <= 256, "FlatFieldCalibrationOptions.cell_size_px = {} must lie in [1, 256]",
                cell_size_px);
  HDRSLAM_CHECK(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0,
                "FlatFieldCalibrationOptions.min_valid_fraction = {} must lie in (0, 1]", min_valid_fraction);
  HDRSLAM_CHECK(min_frames_per_cell >= 1, "FlatFieldCalibrationOptions.min_frames_per_cell = {} must be >= 1",
                min_frames_per_cell);
  HDRSLAM_CHECK(cell_trim_fraction >= 0.0 && cell_trim_fraction < 0.5,
                "FlatFieldCalibrationOptions.cell_trim_fraction = {} must lie in [0, 0.5)", cell_trim_fraction);
  HDRSLAM_CHECK(noise_sigma > 0.0, "FlatFieldCalibrationOptions.noise_sigma = {} must be > 0", noise_sigma);
  HDRSLAM_CHECK(loss_scale > 0.0, "FlatFieldCalibrationOptions.loss_scale = {} must be > 0", loss_scale);
  HDRSLAM_CHECK(gauge_weight > 0.0, "FlatFieldCalibrationOptions.gauge_weight = {} must be > 0", gauge_weight);
  HDRSLAM_CHECK(irls_iterations >= 0, "FlatFieldCalibrationOptions.irls_iterations = {} must be >= 0", irls_iterations);
  HDRSLAM_CHECK(irls_scale > 0.0, "FlatFieldCalibrationOptions.irls_scale = {} must be > 0", irls_scale);
  HDRSLAM_CHECK(normalize_sigma_px >= 0.0, "FlatFieldCalibrationOptions.normalize_sigma_px = {} must be >= 0",
                normalize_sigma_px);
  HDRSLAM_CHECK(min_frames >= 2, "FlatFieldCalibrationOptions.min_frames = {} must be >= 2", min_frames);
  radial.Check();
  std::string why;
  HDRSLAM_CHECK(solver.IsValid(&why), "FlatFieldCalibrationOptions.solver: {}", why);
  return true;
}

bool SceneCalibrationOptions::Check() const {
  HDRSLAM_CHECK(grid_spacing_px >= 2, "SceneCalibrationOptions.grid_spacing_px = {} must be >= 2", grid_spacing_px);
  HDRSLAM_CHECK(sample_step_px >= 1, "SceneCalibrationOptions.sample_step_px = {} must be >= 1", sample_step_px);
  HDRSLAM_CHECK(keyframe_stride >= 1, "SceneCalibrationOptions.keyframe_stride = {} must be >= 1", keyframe_stride);
  HDRSLAM_CHECK(max_points >= 1, "SceneCalibrationOptions.max_points = {} must be >= 1", max_points);
  HDRSLAM_CHECK(min_observations >= 2, "SceneCalibrationOptions.min_observations = {} must be >= 2", min_observations);
  HDRSLAM_CHECK(max_observations_per_point >= min_observations,
                "SceneCalibrationOptions.max_observations_per_point = {} must be >= min_observations ({})",
                max_observations_per_point, min_observations);
  HDRSLAM_CHECK(min_position_spread_px >= 0.0, "SceneCalibrationOptions.min_position_spread_px = {} must be >= 0",
                min_position_spread_px);
  HDRSLAM_CHECK(max_relative_gradient > 0.0, "SceneCalibrationOptions.max_relative_gradient = {} must be > 0",
                max_relative_gradient);
  HDRSLAM_CHECK(depth_tolerance > 0.0 && depth_tolerance < 1.0,
                "SceneCalibrationOptions.depth_tolerance = {} must lie in (0, 1)", depth_tolerance);
  HDRSLAM_CHECK(border_px >= 1, "SceneCalibrationOptions.border_px = {} must be >= 1", border_px);
  HDRSLAM_CHECK(noise_sigma > 0.0, "SceneCalibrationOptions.noise_sigma = {} must be > 0", noise_sigma);
  HDRSLAM_CHECK(loss_scale > 0.0, "SceneCalibrationOptions.loss_scale = {} must be > 0", loss_scale);
  HDRSLAM_CHECK(curvature_sigma > 0.0, "SceneCalibrationOptions.curvature_sigma = {} must be > 0", curvature_sigma);
  radial.Check();
  std::string why;
  HDRSLAM_CHECK(solver.IsValid(&why), "SceneCalibrationOptions.solver: {}", why);
  return true;
}

// ------------------------------------------------------------------------------------------------ loading
std::vector<FlatFieldFrame> LoadFlatFieldFrames(const fs::path& list_or_directory) {
  CheckInputFileOrDirectory(list_or_directory);
  const ExposureStack stack = ReadExposureStack(list_or_directory);
  if (stack.images.empty()) ThrowFileError(stack.source, "no flat-field images listed");
  // Everything is checked before any pixel is read.
  std::vector<cv::Size> sizes;
  std::vector<std::string> sources;
  for (const StackImage& image : stack.images) {
    const std::string where = StackLocation(stack, image);
    HDRSLAM_CHECK(std::isfinite(image.exposure_ms) && image.exposure_ms > 0.0, "{}: exposure {} ms must be > 0",
                  where, image.exposure_ms);
    const ImageInfo info = ReadImageInfo(image.path);
    if (info.bits != 8) ThrowFileError(image.path, fmt::format("{} bits per channel; expected 8", info.bits));
    sizes.emplace_back(info.width, info.height);
    sources.push_back(where);
  }
  CheckFrameSizes(sizes, sources);
  std::vector<FlatFieldFrame> frames;
  Progress progress("reading flat-field images", stack.images.size());
  for (std::size_t k = 0; k < stack.images.size(); ++k) {
    frames.push_back({ReadRgb8(stack.images[k].path), stack.images[k].exposure_ms, sources[k]});
    progress.Step();
  }
  return frames;
}

std::vector<SceneFrame> LoadSceneFrames(const fs::path& directory, CameraInfo* camera, int frame_stride) {
  HDRSLAM_CHECK(frame_stride >= 1, "frame stride {} must be >= 1", frame_stride);
  if (!fs::is_directory(directory)) ThrowFileError(directory, "not a sequence directory");
  SequenceReadOptions read_options;
  read_options.require_depth = true;
  const Sequence sequence = ReadSequence(directory, read_options);
  if (!sequence.has_exposures)
    ThrowFileError(directory / "exposure.txt", "missing: scene mode needs the exposure time of every frame");
  if (!sequence.has_groundtruth)
    ThrowFileError(directory / "groundtruth.txt", "missing: scene mode needs the camera pose of every frame");
  const CameraInfo& info = sequence.camera;
  std::vector<const SequenceFrame*> selected;
  for (std::size_t k = 0; k < sequence.frames.size(); k += frame_stride) {
    const SequenceFrame& frame = sequence.frames[k];
    if (!frame.exposure || !(frame.exposure->exposure_ms > 0.0))
      ThrowFileError(frame.rgb, "no positive exposure time in exposure.txt for this frame");
    if (!frame.world_from_camera) ThrowFileError(frame.rgb, "no pose in groundtruth.txt for this frame");
    if (!frame.depth) ThrowFileError(frame.rgb, "no depth image for this frame");
    const ImageInfo rgb = ReadImageInfo(frame.rgb);
    if (rgb.width != info.width || rgb.height != info.height || rgb.bits != 8)
      ThrowFileError(frame.rgb, fmt::format("image is {}x{} with {} bits; the camera is {}x{} with 8", rgb.width,
                                            rgb.height, rgb.bits, info.width, info.height));
    const ImageInfo depth = ReadImageInfo(*frame.depth);
    if (depth.width != info.width || depth.height != info.height || depth.channels != 1 ||
        (depth.bits != 16 && depth.bits != 32))
      ThrowFileError(*frame.depth, fmt::format("depth is {}x{}, {} channel(s), {} bits; expected {}x{}, one 16-bit "
                                               "or float channel", depth.width, depth.height, depth.channels,
                                               depth.bits, info.width, info.height));
    selected.push_back(&frame);
  }
  if (selected.size() < 2) ThrowFileError(directory, "scene mode needs at least 2 frames");
  std::vector<SceneFrame> frames;
  Progress progress("reading scene frames", selected.size());
  for (const SequenceFrame* frame : selected) {
    SceneFrame out;
    out.rgb = ReadRgb8(frame->rgb);
    const cv::Mat depth = ReadImage(*frame->depth);
    if (depth.depth() == CV_16U)
      depth.convertTo(out.depth_m, CV_32F, 1.0 / info.depth_scale);
    else
      depth.convertTo(out.depth_m, CV_32F);
    out.exposure_ms = frame->exposure->exposure_ms;
    out.gain = frame->exposure->gain;
    out.world_from_camera = *frame->world_from_camera;
    out.source = frame->rgb.string();
    frames.push_back(std::move(out));
    progress.Step();
  }
  if (camera) *camera = info;
  return frames;
}

// --------------------------------------------------------------------------------------------- flat field
VignettingCalibrationResult CalibrateVignettingFlatField(const std::vector<FlatFieldFrame>& frames,
                                                         const InverseResponse& crf,
                                                         const FlatFieldCalibrationOptions& options) {
  options.Check();
  Timer total_timer;
  VignettingCalibrationResult result;
  result.mode = "flat-field";
  result.gauge =
      "V has maximum 1; the per-frame gains have geometric mean 1 and the per-frame lighting gradients have mean "
      "zero (the camera was turned so the gradient direction varied over the frames)";
  HDRSLAM_CHECK(static_cast<int>(frames.size()) >= options.min_frames, "flat field: {} frames given, at least {} needed",
                frames.size(), options.min_frames);
  std::vector<cv::Size> sizes;
  std::vector<std::string> sources;
  for (const FlatFieldFrame& frame : frames) {
    HDRSLAM_CHECK(frame.rgb.type() == CV_8UC3, "{}: expected an 8-bit RGB image", frame.source);
    HDRSLAM_CHECK(std::isfinite(frame.exposure_ms) && frame.exposure_ms > 0.0, "{}: exposure {} ms must be > 0",
                  frame.source, frame.exposure_ms);
    sizes.push_back(frame.rgb.size());
    sources.push_back(frame.source);
  }
  CheckFrameSizes(sizes, sources);

  const int width = frames[0].rgb.cols, height = frames[0].rgb.rows, num_frames = static_cast<int>(frames.size());
  const NormalisedCoords coords(width, height);
  const LinearTable lut = MakeLinearTable(crf);
  const int cell = options.cell_size_px;
  const int ncx = (width + cell - 1) / cell, ncy = (height + cell - 1) / cell, num_cells = ncx * ncy;

  // Robust (trimmed) mean of U(I) / t per cell, frame and channel; NaN where too few pixels are valid.
  std::vector<double> cell_obs(static_cast<std::size_t>(num_frames) * num_cells * 3,
                               std::numeric_limits<double>::quiet_NaN());
  result.frames.resize(num_frames);
  // Progress: cell means per frame, the three channel solves, the two per-pixel passes over the rows.
  Progress progress("flat-field calibration", static_cast<std::size_t>(num_frames) + 3 + 2 * height);
  ParallelFor(0, num_frames, [&](std::size_t k) {
    const FlatFieldFrame& frame = frames[k];
    std::vector<double> values;
    int saturated = 0;
    for (int cy = 0; cy < ncy; ++cy)
      for (int cx = 0; cx < ncx; ++cx) {
        const int x0 = cx * cell, y0 = cy * cell, x1 = std::min(width, x0 + cell), y1 = std::min(height, y0 + cell);
        const int area = (x1 - x0) * (y1 - y0);
        for (int c = 0; c < 3; ++c) {
          values.clear();
          for (int y = y0; y < y1; ++y) {
            const auto* row = frame.rgb.ptr<cv::Vec3b>(y);
            for (int x = x0; x < x1; ++x) {
              const float u = lut[c][row[x][c]];
              if (u > 0.0f) values.push_back(u / frame.exposure_ms);
              else if (row[x][c] > crf.valid_max()) ++saturated;
            }
          }
          if (values.size() >= std::max<std::size_t>(1, std::ceil(options.min_valid_fraction * area)))
            cell_obs[(k * num_cells + cy * ncx + cx) * 3 + c] = TrimmedMean(values, options.cell_trim_fraction);
        }
      }
    result.frames[k].saturated_values = saturated;
    progress.Step();
  });

  // Joint robust fit per channel: log V per cell (Schur-eliminated) and {log a, bx, by} per frame.
  std::vector<std::vector<double>> log_v(3, std::vector<double>(num_cells, 0.0));
  std::vector<std::vector<std::array<double, 3>>> frame_terms(3, std::vector<std::array<double, 3>>(num_frames));
  // Frames without a single unsaturated cell in a channel have no fitted terms there: the per-pixel pass
  // must not use them either.
  std::array<std::vector<bool>, 3> frame_fitted;
  Timer solve_timer;
  int cells_in_fit = 0;
  for (int c = 0; c < 3; ++c, progress.Step()) {
    auto obs = [&](int k, int i) { return cell_obs[(static_cast<std::size_t>(k) * num_cells + i) * 3 + c]; };
    // Initial values: frame level = median of its cells; cell level = median of its ratios to that.
    std::vector<double> scratch;
    std::vector<bool> frame_used(num_frames, false);
    for (int k = 0; k < num_frames; ++k) {
      scratch.clear();
      for (int i = 0; i < num_cells; ++i)
        if (std::isfinite(obs(k, i))) scratch.push_back(std::log(obs(k, i)));
      frame_terms[c][k] = {scratch.empty() ? 0.0 : Median(scratch), 0.0, 0.0};
      frame_used[k] = !scratch.empty();
    }
    std::vector<bool> cell_used(num_cells, false);
    for (int i = 0; i < num_cells; ++i) {
      scratch.clear();
      for (int k = 0; k < num_frames; ++k)
        if (std::isfinite(obs(k, i))) scratch.push_back(std::log(obs(k, i)) - frame_terms[c][k][0]);
      cell_used[i] = static_cast<int>(scratch.size()) >= options.min_frames_per_cell;
      log_v[c][i] = scratch.empty() ? 0.0 : Median(scratch);
    }

    ceres::Problem problem;
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    std::vector<ceres::ResidualBlockId> ids;
    std::vector<bool> frame_in_problem(num_frames, false);
    for (int i = 0; i < num_cells; ++i) {
      if (!cell_used[i]) continue;
      const int x0 = (i % ncx) * cell, y0 = (i / ncx) * cell;  // cell centre: mean of its pixel positions
      const double x = coords.x(0.5 * (x0 + std::min(width, x0 + cell) - 1));
      const double y = coords.y(0.5 * (y0 + std::min(height, y0 + cell) - 1));
      for (int k = 0; k < num_frames; ++k) {
        if (!std::isfinite(obs(k, i))) continue;
        ids.push_back(problem.AddResidualBlock(FlatFieldCellCost::Create(std::log(obs(k, i)), x, y, 1.0 / options.noise_sigma),
                                               new ceres::CauchyLoss(options.loss_scale), &log_v[c][i],
                                               frame_terms[c][k].data()));
        frame_in_problem[k] = true;
      }
      ordering->AddElementToGroup(&log_v[c][i], 0);
    }
    frame_fitted[c] = frame_in_problem;
    std::vector<double*> gauge_blocks;
    for (int k = 0; k < num_frames; ++k) {
      if (!frame_in_problem[k]) continue;
      gauge_blocks.push_back(frame_terms[c][k].data());
      ordering->AddElementToGroup(frame_terms[c][k].data(), 1);
      if (!options.fit_gradient) problem.SetManifold(frame_terms[c][k].data(), new ceres::SubsetManifold(3, {1, 2}));
    }
    if (static_cast<int>(gauge_blocks.size()) < options.min_frames || ids.empty()) {
      result.message = fmt::format("channel {}: only {} frames with unsaturated cells (need {})", ChannelName(c),
                                   gauge_blocks.size(), options.min_frames);
      return result;
    }
    problem.AddResidualBlock(FlatFieldGaugeCost::Create(static_cast<int>(gauge_blocks.size()), options.gauge_weight),
                             nullptr, gauge_blocks);
    ceres::Solver::Options solver = options.solver;
    solver.linear_solver_ordering = ordering;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    spdlog::debug("flat field {}: {}", ChannelName(c), summary.BriefReport());
    result.channels[c].termination = summary.termination_type;
    result.channels[c].residual_rms = ResidualRms(problem, ids, options.noise_sigma);
    result.channels[c].num_residuals = static_cast<int>(ids.size());
    cells_in_fit = std::max(cells_in_fit, static_cast<int>(std::count(cell_used.begin(), cell_used.end(), true)));
    if (summary.termination_type == ceres::FAILURE) {
      result.message = fmt::format("channel {}: solver failed: {}", ChannelName(c), summary.message);
      return result;
    }
    // Gradient statistics: RMS magnitude and the isotropy of their scatter (the gauge needs it near 1).
    double sxx = 0, sxy = 0, syy = 0;
    for (double* b : gauge_blocks) {
      sxx += b[1] * b[1];
      sxy += b[1] * b[2];
      syy += b[2] * b[2];
    }
    const double n = static_cast<double>(gauge_blocks.size());
    sxx /= n, sxy /= n, syy /= n;
    const double mean_eig = 0.5 * (sxx + syy), dev = std::sqrt(0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy);
    result.channels[c].gradient_rms = std::sqrt(sxx + syy);
    result.channels[c].gradient_isotropy = mean_eig > 1e-12 ? (mean_eig - dev) / (mean_eig + dev) : 1.0;
    result.channels[c].gauge_tilt_bound = result.channels[c].gradient_rms / std::sqrt(n);
    for (int k = 0; k < num_frames; ++k) {
      result.frames[k].gain[c] = std::exp(frame_terms[c][k][0]);
      result.frames[k].gradient_x[c] = frame_terms[c][k][1];
      result.frames[k].gradient_y[c] = frame_terms[c][k][2];
    }
    for (int i = 0; i < num_cells; ++i)
      if (!cell_used[i]) log_v[c][i] = std::numeric_limits<double>::quiet_NaN();
  }
  result.solve_seconds = solve_timer.ElapsedSeconds();

  // Per-pixel V: IRLS mean over frames of U(I) / (t a_k (1 + b_k.u)), the noise scale from the per-pixel MAD
  // floored by the channel's median MAD.
  std::vector<cv::Mat> planes(3), spread(3), valid(3);
  for (int c = 0; c < 3; ++c) {
    planes[c] = cv::Mat(height, width, CV_32F, cv::Scalar(0));
    spread[c] = cv::Mat(height, width, CV_32F, cv::Scalar(0));
    valid[c] = cv::Mat(height, width, CV_8U, cv::Scalar(0));
  }
  std::array<double, 3> floor_mad{};
  for (int pass = 0; pass < 2; ++pass) {
    ParallelFor(0, height, [&](std::size_t y) {
      std::vector<double> values, scratch;
      values.reserve(num_frames);
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) {
          values.clear();
          for (int k = 0; k < num_frames; ++k) {
            if (!frame_fitted[c][k]) continue;
            const float u = lut[c][frames[k].rgb.at<cv::Vec3b>(y, x)[c]];
            if (u <= 0.0f) continue;
            const auto& f = frame_terms[c][k];
            const double tilt = 1.0 + f[1] * coords.x(x) + f[2] * coords.y(y);
            if (tilt > 0.0) values.push_back(u / (frames[k].exposure_ms * std::exp(f[0]) * tilt));
          }
          if (values.empty()) continue;
          scratch = values;
          const double median = Median(scratch);
          if (pass == 0) {
            for (double& v : scratch) v = std::abs(v - median) / median;
            spread[c].at<float>(y, x) = static_cast<float>(1.4826 * Median(scratch));
            valid[c].at<uchar>(y, x) = 1;
          } else {
            const double sigma = std::max<double>(spread[c].at<float>(y, x), floor_mad[c]);
            planes[c].at<float>(y, x) = static_cast<float>(
                IrlsMean(values, median, options.irls_scale * sigma, options.irls_iterations));
          }
        }
      progress.Step();
    });
    if (pass == 0)
      for (int c = 0; c < 3; ++c) {
        std::vector<double> mads;
        for (int y = 0; y < height; ++y)
          for (int x = 0; x < width; ++x)
            if (valid[c].at<uchar>(y, x)) mads.push_back(spread[c].at<float>(y, x));
        floor_mad[c] = std::max(1e-4, Median(mads));
      }
  }
  // Pixels never validly observed: the cell value if the cell was fitted, else grown in from the neighbours.
  for (int c = 0; c < 3; ++c) {
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        if (valid[c].at<uchar>(y, x)) continue;
        ++result.channels[c].unobserved_pixels;
        const double v = log_v[c][(y / cell) * ncx + x / cell];
        if (std::isfinite(v)) {
          planes[c].at<float>(y, x) = static_cast<float>(std::exp(v));
          valid[c].at<uchar>(y, x) = 1;
        }
      }
    if (cv::countNonZero(valid[c]) == 0) {
      result.message = fmt::format("channel {}: no pixel was ever validly exposed", ChannelName(c));
      return result;
    }
    FillHoles(planes[c], valid[c]);
  }

  result.map = NormalizeMap(planes, options.normalize_sigma_px);
  result.num_frames = num_frames;
  result.num_cells_or_points = cells_in_fit;
  Summarise(result.map, result.channels);
  FitRadialModels(result.map, options.radial, result.channels);
  result.ok = true;
  result.total_seconds = total_timer.ElapsedSeconds();
  return result;
}

cv::Mat NaiveFlatFieldMap(const std::vector<FlatFieldFrame>& frames, const InverseResponse& crf) {
  HDRSLAM_CHECK(!frames.empty(), "naive flat field: no frames");
  const LinearTable lut = MakeLinearTable(crf);
  const int width = frames[0].rgb.cols, height = frames[0].rgb.rows;
  std::vector<cv::Vec3d> frame_mean(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    cv::Vec3d sum(0, 0, 0), count(0, 0, 0);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) {
          const float u = lut[c][frames[k].rgb.at<cv::Vec3b>(y, x)[c]];
          if (u > 0.0f) sum[c] += u, count[c] += 1;
        }
    for (int c = 0; c < 3; ++c) frame_mean[k][c] = count[c] > 0 ? sum[c] / count[c] : 0.0;
  }
  std::vector<cv::Mat> planes(3);
  for (int c = 0; c < 3; ++c) {
    planes[c] = cv::Mat(height, width, CV_32F, cv::Scalar(0));
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        double sum = 0.0;
        int n = 0;
        for (std::size_t k = 0; k < frames.size(); ++k) {
          const float u = lut[c][frames[k].rgb.at<cv::Vec3b>(y, x)[c]];
          if (u > 0.0f && frame_mean[k][c] > 0.0) sum += u / frame_mean[k][c], ++n;
        }
        planes[c].at<float>(y, x) = n > 0 ? static_cast<float>(sum / n) : 0.0f;
      }
  }
  return NormalizeMap(planes, 0.0);
}

// ------------------------------------------------------------------------------------------ radial model
cv::Mat RadialModel::Render(int width, int height) const {
  cv::Mat plane(height, width, CV_32F);
  const double inv_half_diagonal = 2.0 / std::hypot(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double dx = (x - cx) * inv_half_diagonal, dy = (y - cy) * inv_half_diagonal, r2 = dx * dx + dy * dy;
      plane.at<float>(y, x) = static_cast<float>(scale * (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))));
    }
  return plane;
}

RadialModel FitRadialModel(const cv::Mat& plane, const RadialModelOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!plane.empty() && plane.type() == CV_32F, "radial model: expected a CV_32F map");
  double params[6] = {1.0, 0.5 * (plane.cols - 1), 0.5 * (plane.rows - 1), 0.0, 0.0, 0.0};
  double max_value = 0.0;
  cv::minMaxLoc(plane, nullptr, &max_value);
  params[0] = max_value;
  const double inv_half_diagonal = 2.0 / std::hypot(plane.cols, plane.rows);
  ceres::Problem problem;
  for (int y = 0; y < plane.rows; y += options.sample_step_px)
    for (int x = 0; x < plane.cols; x += options.sample_step_px) {
      const float v = plane.at<float>(y, x);
      if (v > 0.0f) problem.AddResidualBlock(RadialVignettingCost::Create(x, y, v, inv_half_diagonal), nullptr, params);
    }
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_QR;
  solver.max_num_iterations = 100;
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  RadialModel model{params[0], params[1], params[2], params[3], params[4], params[5], 0.0};
  const cv::Mat rendered = model.Render(plane.cols, plane.rows);
  cv::Mat relative = (rendered - plane) / plane;
  model.rms_difference = std::sqrt(cv::mean(relative.mul(relative))[0]);
  return model;
}

std::array<double, 3> RmsRelativeError(const cv::Mat& estimate, const cv::Mat& truth) {
  HDRSLAM_CHECK(estimate.size() == truth.size() && estimate.type() == CV_32FC3 && truth.type() == CV_32FC3,
                "RMS error: maps must be CV_32FC3 of the same size");
  cv::Mat relative = (estimate - truth) / truth;
  const cv::Scalar mean_square = cv::mean(relative.mul(relative));
  return {std::sqrt(mean_square[0]), std::sqrt(mean_square[1]), std::sqrt(mean_square[2])};
}

// ------------------------------------------------------------------------------------------------ scene
namespace {

struct SceneObservation {
  float u, v;                 // pixel position
  std::array<float, 3> value; // U(I) / (t gain), bilinear; kInvalid where a neighbour is not valid
};

struct ScenePoint {
  std::vector<SceneObservation> observations;
};

// Bilinear sample of a linearised image (CV_32FC3, kInvalid marks invalid) per channel.
std::array<float, 3> SampleBilinear(const cv::Mat& linear, float u, float v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const float fx = u - x0, fy = v - y0;
  std::array<float, 3> out{};
  const cv::Vec3f& a = linear.at<cv::Vec3f>(y0, x0);
  const cv::Vec3f& b = linear.at<cv::Vec3f>(y0, x0 + 1);
  const cv::Vec3f& c = linear.at<cv::Vec3f>(y0 + 1, x0);
  const cv::Vec3f& d = linear.at<cv::Vec3f>(y0 + 1, x0 + 1);
  for (int ch = 0; ch < 3; ++ch) {
    if (a[ch] <= 0 || b[ch] <= 0 || c[ch] <= 0 || d[ch] <= 0) {
      out[ch] = kInvalid;
      continue;
    }
    out[ch] = (1 - fx) * (1 - fy) * a[ch] + fx * (1 - fy) * b[ch] + (1 - fx) * fy * c[ch] + fx * fy * d[ch];
  }
  return out;
}

}  // namespace

VignettingCalibrationResult CalibrateVignettingFromScene(const std::vector<SceneFrame>& frames,
                                                         const CameraInfo& camera, const InverseResponse& crf,
                                                         const SceneCalibrationOptions& options) {
  options.Check();
  camera.Check();
  Timer total_timer;
  VignettingCalibrationResult result;
  result.mode = "scene";
  result.gauge = "V has maximum 1 (the centre node is held at log V = 0 during the fit, then the map is rescaled); "
                 "the scene is static and Lambertian, exposures and gains are known";
  HDRSLAM_CHECK(frames.size() >= 2, "scene mode: {} frames given, at least 2 needed", frames.size());
  const int width = camera.width, height = camera.height;
  for (const SceneFrame& frame : frames) {
    HDRSLAM_CHECK(frame.rgb.type() == CV_8UC3 && frame.rgb.cols == width && frame.rgb.rows == height,
                  "{}: expected an 8-bit RGB image of the camera's size {}x{}", frame.source, width, height);
    HDRSLAM_CHECK(frame.depth_m.type() == CV_32F && frame.depth_m.size() == frame.rgb.size(),
                  "{}: depth must be CV_32F metres of the image's size", frame.source);
    HDRSLAM_CHECK(std::isfinite(frame.exposure_ms) && frame.exposure_ms > 0.0 && frame.gain > 0.0,
                  "{}: exposure {} ms and gain {} must be > 0", frame.source, frame.exposure_ms, frame.gain);
  }
  const int num_frames = static_cast<int>(frames.size());

  // Linearised frames, eq. (2) without V: U(I) / (t gain).
  const LinearTable lut = MakeLinearTable(crf);
  std::vector<cv::Mat> linear(num_frames);
  std::vector<Eigen::Isometry3d> camera_from_world(num_frames);
  ParallelFor(0, num_frames, [&](std::size_t k) {
    linear[k] = cv::Mat(height, width, CV_32FC3);
    const double scale = 1.0 / (frames[k].exposure_ms * frames[k].gain);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) {
          const float u = lut[c][frames[k].rgb.at<cv::Vec3b>(y, x)[c]];
          linear[k].at<cv::Vec3f>(y, x)[c] = u > 0.0f ? static_cast<float>(u * scale) : kInvalid;
        }
    camera_from_world[k] = frames[k].world_from_camera.inverse();
  });

  // Surface points from keyframes and their observations in all frames (occlusion by depth consistency).
  const PinholeCamera lens(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  std::vector<ScenePoint> points;
  const int border = options.border_px;
  // Long sequences: keyframes are sampled more sparsely so that about twice max_points candidates are made in
  // all (they are thinned to max_points below), and each point is looked up in every frame_step-th frame only.
  const int num_keyframes = (num_frames + options.keyframe_stride - 1) / options.keyframe_stride;
  const double per_keyframe = 2.0 * options.max_points / num_keyframes;
  const int step = std::max(options.sample_step_px,
                            static_cast<int>(std::ceil(std::sqrt(static_cast<double>(width) * height / per_keyframe))));
  const int frame_step = std::max(1, (num_frames + options.max_observations_per_point - 1) /
                                         options.max_observations_per_point);
  for (int kf = 0; kf < num_frames; kf += options.keyframe_stride) {
    std::vector<std::vector<ScenePoint>> rows((height - 2 * border) / step + 1);
    ParallelFor(0, rows.size(), [&](std::size_t r) {
      const int y = border + static_cast<int>(r) * step;
      if (y >= height - border) return;
      for (int x = border; x < width - border; x += step) {
        const float z = frames[kf].depth_m.at<float>(y, x);
        const cv::Vec3f& centre = linear[kf].at<cv::Vec3f>(y, x);
        if (!(z > 0.0f) || centre[1] <= 0.0f) continue;
        const cv::Vec3f &l = linear[kf].at<cv::Vec3f>(y, x - 1), &rr = linear[kf].at<cv::Vec3f>(y, x + 1);
        const cv::Vec3f &up = linear[kf].at<cv::Vec3f>(y - 1, x), &dn = linear[kf].at<cv::Vec3f>(y + 1, x);
        if (l[1] <= 0 || rr[1] <= 0 || up[1] <= 0 || dn[1] <= 0) continue;
        const double gradient = 0.5 * std::hypot(rr[1] - l[1], dn[1] - up[1]) / centre[1];
        if (gradient > options.max_relative_gradient) continue;
        const Eigen::Vector3d world = frames[kf].world_from_camera * lens.Backproject(x, y, z);
        ScenePoint point;
        float min_u = 1e9f, max_u = -1e9f, min_v = 1e9f, max_v = -1e9f;
        for (int k = kf % frame_step; k < num_frames; k += frame_step) {  // the keyframe itself included
          const Eigen::Vector3d p = camera_from_world[k] * world;
          if (p.z() <= 0.0) continue;
          const Eigen::Vector2d pixel = lens.Project(p);  // raw pixel: V is a property of the sensor
          const double u = pixel.x(), v = pixel.y();
          if (u < border || v < border || u > width - 1 - border || v > height - 1 - border) continue;
          const float measured = frames[k].depth_m.at<float>(static_cast<int>(std::lround(v)), static_cast<int>(std::lround(u)));
          if (!(measured > 0.0f) || std::abs(measured - p.z()) > options.depth_tolerance * p.z()) continue;
          SceneObservation observation{static_cast<float>(u), static_cast<float>(v),
                                       SampleBilinear(linear[k], static_cast<float>(u), static_cast<float>(v))};
          point.observations.push_back(observation);
          min_u = std::min(min_u, observation.u), max_u = std::max(max_u, observation.u);
          min_v = std::min(min_v, observation.v), max_v = std::max(max_v, observation.v);
        }
        if (static_cast<int>(point.observations.size()) < options.min_observations) continue;
        if (std::hypot(max_u - min_u, max_v - min_v) < options.min_position_spread_px) continue;
        rows[r].push_back(std::move(point));
      }
    });
    for (auto& row : rows)
      for (auto& point : row) points.push_back(std::move(point));
  }
  if (static_cast<int>(points.size()) > options.max_points) {
    std::vector<ScenePoint> thinned;
    const double step = static_cast<double>(points.size()) / options.max_points;
    for (int i = 0; i < options.max_points; ++i) thinned.push_back(std::move(points[static_cast<std::size_t>(i * step)]));
    points = std::move(thinned);
  }
  result.num_frames = num_frames;
  result.num_cells_or_points = static_cast<int>(points.size());
  if (points.size() < 10) {
    result.message = fmt::format("only {} surface points were seen at different image positions; move the camera "
                                 "more (or check poses and depth)", points.size());
    return result;
  }

  // Joint fit per channel: log L per point (Schur-eliminated) and log V on the node grid.
  const int spacing = options.grid_spacing_px;
  const int gnx = (width - 1 + spacing - 1) / spacing + 1, gny = (height - 1 + spacing - 1) / spacing + 1;
  const double h = static_cast<double>(spacing) / std::max(width, height);
  std::vector<cv::Mat> planes(3);
  Timer solve_timer;
  Progress progress("scene vignetting fit (3 channels)", 3);
  for (int c = 0; c < 3; ++c, progress.Step()) {
    std::vector<double> nodes(static_cast<std::size_t>(gnx) * gny, 0.0);
    std::vector<double> log_radiance(points.size(), 0.0);
    ceres::Problem problem;
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    std::vector<ceres::ResidualBlockId> ids;
    for (std::size_t p = 0; p < points.size(); ++p) {
      double sum = 0.0;
      int n = 0;
      for (const auto& o : points[p].observations)
        if (o.value[c] > 0.0f) sum += std::log(o.value[c]), ++n;
      if (n < options.min_observations) continue;
      log_radiance[p] = sum / n;
      for (const auto& o : points[p].observations) {
        if (o.value[c] <= 0.0f) continue;
        const double gx = o.u / spacing, gy = o.v / spacing;
        const int i0 = std::clamp(static_cast<int>(gx), 0, gnx - 2), j0 = std::clamp(static_cast<int>(gy), 0, gny - 2);
        double* n00 = &nodes[j0 * gnx + i0];
        ids.push_back(problem.AddResidualBlock(
            SceneObservationCost::Create(std::log(o.value[c]), gx - i0, gy - j0, 1.0 / options.noise_sigma),
            new ceres::CauchyLoss(options.loss_scale), &log_radiance[p], n00, n00 + 1, n00 + gnx, n00 + gnx + 1));
      }
      ordering->AddElementToGroup(&log_radiance[p], 0);
    }
    if (ids.empty()) {
      result.message = fmt::format("channel {}: no valid observations", ChannelName(c));
      return result;
    }
    // Second-difference prior along rows and columns; nodes untouched by data are fixed by it alone.
    const double inv_sigma = 1.0 / (options.curvature_sigma * h * h);
    for (int j = 0; j < gny; ++j)
      for (int i = 0; i < gnx; ++i) {
        double* node = &nodes[j * gnx + i];
        if (i > 0 && i < gnx - 1)
          problem.AddResidualBlock(SecondDifferenceCost::Create(inv_sigma), nullptr, node - 1, node, node + 1);
        if (j > 0 && j < gny - 1)
          problem.AddResidualBlock(SecondDifferenceCost::Create(inv_sigma), nullptr, node - gnx, node, node + gnx);
      }
    for (double& node : nodes)
      if (problem.HasParameterBlock(&node)) ordering->AddElementToGroup(&node, 1);
    double* centre = &nodes[(gny / 2) * gnx + gnx / 2];
    if (problem.HasParameterBlock(centre)) problem.SetParameterBlockConstant(centre);
    ceres::Solver::Options solver = options.solver;
    solver.linear_solver_ordering = ordering;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    spdlog::debug("scene {}: {}", ChannelName(c), summary.BriefReport());
    result.channels[c].termination = summary.termination_type;
    result.channels[c].residual_rms = ResidualRms(problem, ids, options.noise_sigma);
    result.channels[c].num_residuals = static_cast<int>(ids.size());
    if (summary.termination_type == ceres::FAILURE) {
      result.message = fmt::format("channel {}: solver failed: {}", ChannelName(c), summary.message);
      return result;
    }
    // Per-pixel map: the node grid interpolated bilinearly (in log V).
    planes[c] = cv::Mat(height, width, CV_32F);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const double gx = static_cast<double>(x) / spacing, gy = static_cast<double>(y) / spacing;
        const int i0 = std::clamp(static_cast<int>(gx), 0, gnx - 2), j0 = std::clamp(static_cast<int>(gy), 0, gny - 2);
        const double fx = gx - i0, fy = gy - j0;
        const double* n00 = &nodes[j0 * gnx + i0];
        const double log_v = (1 - fx) * (1 - fy) * n00[0] + fx * (1 - fy) * n00[1] + (1 - fx) * fy * n00[gnx] +
                             fx * fy * n00[gnx + 1];
        planes[c].at<float>(y, x) = static_cast<float>(std::exp(log_v));
      }
  }
  result.solve_seconds = solve_timer.ElapsedSeconds();
  result.map = NormalizeMap(planes, 0.0);
  Summarise(result.map, result.channels);
  FitRadialModels(result.map, options.radial, result.channels);
  result.ok = true;
  result.total_seconds = total_timer.ElapsedSeconds();
  return result;
}

// ---------------------------------------------------------------------------------------------- reports
std::string VignettingCalibrationResult::BriefReport() const {
  if (!ok) return fmt::format("{} vignetting calibration failed: {}", mode, message);
  return fmt::format("{} vignetting: {} frames, {} {}, corners R {:.3f} G {:.3f} B {:.3f} of the maximum, "
                     "residual RMS {:.4f}/{:.4f}/{:.4f}, {:.2f} s",
                     mode, num_frames, num_cells_or_points, mode == "scene" ? "points" : "cells",
                     channels[0].corner_mean, channels[1].corner_mean, channels[2].corner_mean,
                     channels[0].residual_rms, channels[1].residual_rms, channels[2].residual_rms, total_seconds);
}

nlohmann::json VignettingCalibrationResult::ToJson() const {
  nlohmann::json report;
  report["mode"] = mode;
  report["ok"] = ok;
  report["message"] = message;
  report["gauge"] = gauge;
  report["num_frames"] = num_frames;
  report[mode == "scene" ? "num_points" : "num_cells"] = num_cells_or_points;
  report["solve_seconds"] = solve_seconds;
  report["total_seconds"] = total_seconds;
  if (!map.empty()) report["size"] = {map.cols, map.rows};
  for (int c = 0; c < 3; ++c) {
    const ChannelSummary& s = channels[c];
    nlohmann::json channel = {{"min", s.min},
                              {"max", s.max},
                              {"corner_mean", s.corner_mean},
                              {"residual_rms", s.residual_rms},
                              {"num_residuals", s.num_residuals},
                              {"unobserved_pixels", s.unobserved_pixels},
                              {"solver_termination", ceres::TerminationTypeToString(s.termination)}};
    if (mode == "flat-field") {
      channel["gradient_rms"] = s.gradient_rms;
      channel["gradient_isotropy"] = s.gradient_isotropy;
      channel["gauge_tilt_bound"] = s.gauge_tilt_bound;
    }
    if (s.radial)
      channel["radial_model"] = {{"scale", s.radial->scale}, {"centre_px", {s.radial->cx, s.radial->cy}},
                                 {"k", {s.radial->k1, s.radial->k2, s.radial->k3}},
                                 {"rms_difference", s.radial->rms_difference}};
    report["channels"][ChannelName(c)] = channel;
  }
  for (const FlatFieldFrameTerms& f : frames)
    report["frames"].push_back({{"gain", f.gain},
                                {"gradient_x", f.gradient_x},
                                {"gradient_y", f.gradient_y},
                                {"saturated_values", f.saturated_values}});
  return report;
}

}  // namespace hdrslam
