// The radial vignetting model fitted to a calibrated map, and the map comparison
// (radiometry/vignetting_calibration.h).
#include "hdrslam/radiometry/vignetting_calibration.h"

#include <cmath>

#include "hdrslam/radiometry/vignetting_costs.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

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

}  // namespace hdrslam
