// The flat-field vignetting calibration (radiometry/vignetting_calibration.h): frames of a uniform target.
#include "hdrslam/radiometry/vignetting_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/radiometry/vignetting_calibration_internal.h"
#include "hdrslam/radiometry/vignetting_costs.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/statistics.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace fs = std::filesystem;
using namespace vignetting_internal;

namespace {

// Normalised image coordinates of the flat-field model: [-0.5, 0.5] along the longer side.
struct NormalisedCoords {
  double cx, cy, inv_side;
  NormalisedCoords(int width, int height)
      : cx(0.5 * (width - 1)), cy(0.5 * (height - 1)), inv_side(1.0 / std::max(width, height)) {}
  double x(double px) const { return (px - cx) * inv_side; }
  double y(double py) const { return (py - cy) * inv_side; }
};

}  // namespace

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
    const std::string failure =
        SolveChannel(problem, options.solver, ordering, ids, options.noise_sigma, "flat field", c, result.channels[c]);
    cells_in_fit = std::max(cells_in_fit, static_cast<int>(std::count(cell_used.begin(), cell_used.end(), true)));
    if (!failure.empty()) {
      result.message = failure;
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
          const double median = Median(values);
          if (pass == 0) {
            scratch.resize(values.size());
            for (std::size_t k = 0; k < values.size(); ++k) scratch[k] = std::abs(values[k] - median) / median;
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
        floor_mad[c] = std::max(1e-4, Median(std::move(mads)));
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

}  // namespace hdrslam
