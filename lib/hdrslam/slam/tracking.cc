// Frame-to-model tracking (section 4.3, ElasticFusion's formulation): the frame's vertices are moved into the
// prediction's camera by the pose estimate and compared there with the predicted surface (point-to-plane ICP)
// and with the predicted log radiance (photometric term), coarse to fine, one 6x6 Gauss-Newton system per
// iteration accumulated over rows in parallel.
#include "hdrslam/slam/tracking.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/slam/kernels/tracking_row_kernel.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using internal::NormalEquations;
using internal::RowInput;
using internal::RowTerms;

constexpr double kPi = 3.14159265358979323846;
// The robust scale sigma of the photometric residual: the RMS of the previous iteration's inliers.
constexpr double kMinPhotometricSigma = 0.01;      // stops; its floor (noise-free input)
constexpr double kInitialPhotometricSigma = 0.25;  // stops; before any residual was measured
constexpr double kHuberK = 1.345;                  // Huber threshold in sigma (95% efficiency for Gaussian noise)
// An eigenvalue of A below this fraction of the largest marks a direction the data does not constrain.
constexpr double kMinRelativeEigenvalue = 1e-7;
// A level has converged when an increment moves the pose by less than this, in metres and in radians. 1e-5 rad
// turns a point at the 3-4 m depth range of the sensor by 0.03-0.04 mm and 1e-5 m is 0.01 mm: both far below
// the depth noise (millimetres), the ~1 mm trajectory error and the resolution of a single float vertex map, so
// further Gauss-Newton steps only chase rounding. (At 1e-7 no level ever stopped early: every frame ran all
// iterations.)
constexpr double kMinTranslationStep = 1e-5;
constexpr double kMinRotationStep = 1e-5;

// A frame level as structure of arrays, made once per TrackFrame: vertex x, y, z and normal x, y, z, each
// width * height floats, and the smoothed intensity (continuous CV_32F).
struct FrameArrays {
  std::array<std::vector<float>, 6> channel;
  cv::Mat intensity;
};

// Scratch buffers reused from call to call by their holder (TrackingWorkspace; no allocation per frame once warm).
struct Workspace {
  std::array<cv::Mat, kPyramidLevels> photometric;  // CV_32FC3: smoothed predicted I, dI/du, dI/dv
  std::array<FrameArrays, kPyramidLevels> frame;
  cv::Mat smoothed, scratch;                        // CV_32F
  std::vector<NormalEquations> rows;
  std::vector<RowTerms> terms;  // one per block of rows
};

// The [1 2 1] / 4 binomial filter in x and y. Both images are smoothed alike before they are compared: the
// photometric term linearises the intensity, so detail finer than a pixel (aliased texture, in a simulator's
// one-ray-per-pixel images or a sharp lens) only adds bias and local minima. NaN spreads by one pixel (a
// saturated pixel never leaks into its neighbours' values); the image border is NaN.
void Smooth(const cv::Mat& in, int num_threads, cv::Mat* scratch, cv::Mat* out) {
  const int width = in.cols, height = in.rows;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  scratch->create(in.size(), CV_32F);
  out->create(in.size(), CV_32F);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const float* c = in.ptr<float>(static_cast<int>(row));
    float* o = scratch->ptr<float>(static_cast<int>(row));
    o[0] = nan;
    for (int x = 1; x < width - 1; ++x) o[x] = 0.25f * (c[x - 1] + c[x + 1]) + 0.5f * c[x];
    if (width > 1) o[width - 1] = nan;
  }, num_threads);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    float* o = out->ptr<float>(y);
    if (y == 0 || y == height - 1) {
      for (int x = 0; x < width; ++x) o[x] = nan;
      return;
    }
    const float* up = scratch->ptr<float>(y - 1);
    const float* c = scratch->ptr<float>(y);
    const float* down = scratch->ptr<float>(y + 1);
    for (int x = 0; x < width; ++x) o[x] = 0.25f * (up[x] + down[x]) + 0.5f * c[x];
  }, num_threads);
}

// (I, dI/du, dI/dv) of the predicted intensity by central differences; NaN where a neighbour is invalid, so that
// bilinear sampling next to saturated or empty pixels is NaN too and skipped.
void PhotometricImage(const cv::Mat& intensity, int num_threads, cv::Mat* out) {
  out->create(intensity.size(), CV_32FC3);
  const int width = intensity.cols, height = intensity.rows;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const float* c = intensity.ptr<float>(y);
    cv::Vec3f* o = out->ptr<cv::Vec3f>(y);
    if (y == 0 || y == height - 1) {
      for (int x = 0; x < width; ++x) o[x] = cv::Vec3f(c[x], nan, nan);
      return;
    }
    const float* up = intensity.ptr<float>(y - 1);
    const float* down = intensity.ptr<float>(y + 1);
    o[0] = cv::Vec3f(c[0], nan, nan);
    for (int x = 1; x < width - 1; ++x)
      o[x] = cv::Vec3f(c[x], 0.5f * (c[x + 1] - c[x - 1]), 0.5f * (down[x] - up[x]));
    if (width > 1) o[width - 1] = cv::Vec3f(c[width - 1], nan, nan);
  }, num_threads);
}

// The frame level's vertices and normals as one float array per coordinate.
void SplitFrameLevel(const FrameLevel& level, int num_threads, FrameArrays* out) {
  const int width = level.vertex.cols, height = level.vertex.rows;
  const std::size_t size = static_cast<std::size_t>(width) * height;
  for (auto& channel : out->channel) channel.resize(size);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t y) {
    const float* vertex = level.vertex.ptr<float>(static_cast<int>(y));
    const float* normal = level.normal.ptr<float>(static_cast<int>(y));
    const std::size_t row = y * width;
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) {
        out->channel[c][row + x] = vertex[3 * x + c];
        out->channel[3 + c][row + x] = normal[3 * x + c];
      }
  }, num_threads);
}

// Everything one pass over a level needs; the pose is prediction_from_frame (the frame's camera into the
// prediction's camera).
struct Pass {
  const FrameLevel* frame = nullptr;
  const PredictedLevel* prediction = nullptr;
  const FrameArrays* frame_arrays = nullptr;  // the frame level as structure of arrays
  const cv::Mat* photometric = nullptr;       // null: geometry only
  Eigen::Matrix3f rotation;
  Eigen::Vector3f translation;
  float max_distance2_m2 = 0.0f;
  float min_normal_cos = 0.0f;
  float max_photometric_residual = 0.0f;
  float icp_weight2 = 0.0f;  // w^2 of A = A_rgb + w^2 A_icp
  float sigma = 1.0f;        // robust scale of the photometric residual (stops): sets the Huber threshold
};

RowInput MakeRowInput(const Pass& pass) {
  RowInput in;
  const FrameArrays& f = *pass.frame_arrays;
  in.px = f.channel[0].data(), in.py = f.channel[1].data(), in.pz = f.channel[2].data();
  in.nx = f.channel[3].data(), in.ny = f.channel[4].data(), in.nz = f.channel[5].data();
  in.intensity = pass.photometric ? f.intensity.ptr<float>(0) : nullptr;
  in.width = pass.frame->vertex.cols;
  const PredictedLevel& p = *pass.prediction;
  in.predicted_vertex = p.vertex.ptr<float>(0);
  in.predicted_normal = p.normal.ptr<float>(0);
  in.vertex_step = static_cast<int>(p.vertex.step1());
  in.normal_step = static_cast<int>(p.normal.step1());
  in.photometric = pass.photometric ? pass.photometric->ptr<float>(0) : nullptr;
  in.photometric_step = pass.photometric ? static_cast<int>(pass.photometric->step1()) : 0;
  in.predicted_width = p.intrinsics.width, in.predicted_height = p.intrinsics.height;
  in.fx = p.intrinsics.fx, in.fy = p.intrinsics.fy, in.cx = p.intrinsics.cx, in.cy = p.intrinsics.cy;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) in.r[3 * i + j] = pass.rotation(i, j);
    in.t[i] = pass.translation(i);
  }
  in.max_distance2_m2 = pass.max_distance2_m2;
  in.min_normal_cos = pass.min_normal_cos;
  in.max_photometric_residual = pass.max_photometric_residual;
  in.icp_weight2 = pass.icp_weight2;
  in.huber = static_cast<float>(kHuberK) * pass.sigma;
  return in;
}

// One pass over a level: per-row sums in parallel (one contiguous block of rows per thread), reduced in row
// order (the same result for any thread count).
NormalEquations Accumulate(const Pass& pass, int num_threads, Workspace* workspace) {
  const int rows = pass.frame->vertex.rows;
  workspace->rows.resize(static_cast<std::size_t>(rows));
  const RowInput in = MakeRowInput(pass);
  const std::size_t blocks = std::min<std::size_t>(ConcurrentThreadCount(num_threads), static_cast<std::size_t>(rows));
  if (workspace->terms.size() < blocks) workspace->terms.resize(blocks);
  for (std::size_t block = 0; block < blocks; ++block)
    if (workspace->terms[block].padded < in.width) workspace->terms[block].Resize(in.width);
  ParallelFor(0, blocks, [&](std::size_t block) {
    RowTerms* terms = &workspace->terms[block];
    const int first = static_cast<int>(rows * block / blocks), last = static_cast<int>(rows * (block + 1) / blocks);
    for (int y = first; y < last; ++y) {
      NormalEquations* sums = &workspace->rows[static_cast<std::size_t>(y)];
      *sums = NormalEquations{};
      internal::TrackingRow(in, y, terms, sums);
    }
  }, static_cast<int>(blocks));
  NormalEquations total;
  for (int y = 0; y < rows; ++y) total += workspace->rows[static_cast<std::size_t>(y)];
  return total;
}

// The Gauss-Newton step A xi = -b. An LDLT when A is well conditioned; otherwise the step is restricted to the
// directions the data constrains (the others keep the current estimate) and `degenerate` is set.
bool SolveStep(const NormalEquations& sums, Vector6d* xi, bool* degenerate) {
  const Matrix6d a = sums.A();
  const Vector6d b = sums.b();
  if (!a.allFinite() || !b.allFinite()) return false;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(a);
  if (eigen.info() != Eigen::Success) return false;
  const Vector6d lambda = eigen.eigenvalues();  // ascending
  if (!(lambda(5) > 0.0)) return false;
  if (lambda(0) > kMinRelativeEigenvalue * lambda(5)) {
    *degenerate = false;
    const Eigen::LDLT<Matrix6d> ldlt(a);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    *xi = ldlt.solve(-b);
  } else {
    *degenerate = true;
    xi->setZero();
    for (int i = 0; i < 6; ++i) {
      if (lambda(i) <= kMinRelativeEigenvalue * lambda(5)) continue;
      const Vector6d direction = eigen.eigenvectors().col(i);
      *xi -= direction.dot(b) / lambda(i) * direction;
    }
  }
  return xi->allFinite();
}

Pass MakePass(const FrameLevel& frame, const PredictedLevel& prediction, const Workspace& workspace, int level,
              const Eigen::Isometry3d& prediction_from_frame, const TrackingOptions& options, double sigma) {
  Pass pass;
  pass.frame = &frame;
  pass.prediction = &prediction;
  pass.frame_arrays = &workspace.frame[level];
  if (options.use_photometric) pass.photometric = &workspace.photometric[level];
  pass.rotation = prediction_from_frame.linear().cast<float>();
  pass.translation = prediction_from_frame.translation().cast<float>();
  pass.max_distance2_m2 = static_cast<float>(options.max_point_distance_m * options.max_point_distance_m);
  pass.min_normal_cos = static_cast<float>(std::cos(options.max_normal_angle_deg * kPi / 180.0));
  pass.max_photometric_residual = static_cast<float>(options.max_photometric_residual);
  pass.icp_weight2 = static_cast<float>(options.icp_weight * options.icp_weight);
  pass.sigma = static_cast<float>(sigma);
  return pass;
}

void CheckLevelMaps(const char* what, int level, const Intrinsics& k, const cv::Mat& vertex, const cv::Mat& normal,
                    const cv::Mat& intensity) {
  const cv::Size size(k.width, k.height);
  HDRSLAM_CHECK(vertex.type() == CV_32FC3 && vertex.size() == size && normal.type() == CV_32FC3 &&
                    normal.size() == size && intensity.type() == CV_32F && intensity.size() == size,
                "TrackFrame: {} level {} must hold CV_32FC3 vertex and normal and CV_32F intensity maps of its "
                "intrinsics' size {}x{}{}",
                what, level, k.width, k.height,
                std::string(what) == "prediction" && level > 0 ? " (BuildPredictionPyramid fills levels 1..)" : "");
}

bool HasPrediction(const ModelPrediction& prediction) {
  const cv::Mat& vertex = prediction.levels[0].vertex;
  if (vertex.empty()) return false;
  for (int y = 0; y < vertex.rows; ++y) {
    const cv::Vec3f* row = vertex.ptr<cv::Vec3f>(y);
    for (int x = 0; x < vertex.cols; ++x)
      if (row[x][2] > 0.0f) return true;
  }
  return false;
}

}  // namespace

bool TrackingOptions::Check() const {
  for (int level = 0; level < kPyramidLevels; ++level)
    HDRSLAM_CHECK(iterations[level] >= 0 && iterations[level] <= 1000,
                  "TrackingOptions.iterations[{}] = {} must lie in [0, 1000]", level, iterations[level]);
  HDRSLAM_CHECK_OPTION_FINITE_GE(TrackingOptions, icp_weight, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(TrackingOptions, max_point_distance_m, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN(TrackingOptions, max_normal_angle_deg, 0, 90);
  HDRSLAM_CHECK_OPTION_FINITE_GT(TrackingOptions, max_photometric_residual, 0);
  HDRSLAM_CHECK_OPTION_IN(TrackingOptions, min_inlier_ratio, 0, 1);
  HDRSLAM_CHECK_OPTION_GT(TrackingOptions, max_icp_rmse_m, 0);
  HDRSLAM_CHECK_OPTION_GT(TrackingOptions, max_translation_m, 0);
  HDRSLAM_CHECK_OPTION_GT(TrackingOptions, max_rotation_deg, 0);
  HDRSLAM_CHECK_OPTION_GE(TrackingOptions, num_threads, 0);
  HDRSLAM_CHECK(use_photometric || icp_weight > 0.0,
                "TrackingOptions.icp_weight = 0 with use_photometric = false leaves no term to track with");
  return true;
}

std::string TrackingResult::BriefReport() const {
  return fmt::format("{}: icp {} inliers ({:.1f}%), rmse {:.2f} mm; photometric {} inliers, rmse {:.3f} stops; "
                     "{} iterations",
                     ok ? "ok" : "FAILED (" + failure + ")", icp_inliers, 100.0 * inlier_ratio, 1e3 * icp_rmse_m,
                     photometric_inliers, photometric_rmse, iterations);
}

struct TrackingWorkspace : Workspace {};

std::shared_ptr<TrackingWorkspace> MakeTrackingWorkspace() { return std::make_shared<TrackingWorkspace>(); }

TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options) {
  options.Check();
  TrackingWorkspace workspace;
  return TrackFrame(frame, prediction, initial_guess, options, &workspace);
}

TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options,
                          TrackingWorkspace* workspace_of_caller) {
  TrackingResult result;
  result.world_from_camera = initial_guess;
  for (int level = 0; level < kPyramidLevels; ++level) {
    const FrameLevel& f = frame.levels[level];
    CheckLevelMaps("frame", level, f.intrinsics, f.vertex, f.normal, f.intensity);
  }
  if (!HasPrediction(prediction)) {
    result.failure = "empty prediction";
    return result;
  }
  for (int level = 0; level < kPyramidLevels; ++level) {
    const PredictedLevel& p = prediction.levels[level];
    CheckLevelMaps("prediction", level, p.intrinsics, p.vertex, p.normal, p.intensity);
  }

  Workspace& workspace = *workspace_of_caller;
  for (int level = 0; level < kPyramidLevels; ++level) {
    SplitFrameLevel(frame.levels[level], options.num_threads, &workspace.frame[level]);
    if (!options.use_photometric) continue;
    Smooth(prediction.levels[level].intensity, options.num_threads, &workspace.scratch, &workspace.smoothed);
    PhotometricImage(workspace.smoothed, options.num_threads, &workspace.photometric[level]);
    Smooth(frame.levels[level].intensity, options.num_threads, &workspace.scratch, &workspace.frame[level].intensity);
  }

  // The estimate is the frame's camera in the prediction's camera; increments are left-multiplied there,
  // q <- exp(xi) q, matching the Jacobians of AccumulateRow.
  const Eigen::Isometry3d camera_from_world = prediction.world_from_camera.inverse();
  Eigen::Isometry3d prediction_from_frame = camera_from_world * initial_guess;
  double sigma = kInitialPhotometricSigma;
  bool solver_failed = false;
  for (int level = kPyramidLevels - 1; level >= 0 && !solver_failed; --level) {
    for (int iteration = 0; iteration < options.iterations[level]; ++iteration) {
      const Pass pass = MakePass(frame.levels[level], prediction.levels[level], workspace, level,
                                 prediction_from_frame, options, sigma);
      const NormalEquations sums = Accumulate(pass, options.num_threads, &workspace);
      ++result.iterations;
      if (sums.photometric_inliers > 0)
        sigma = std::max(kMinPhotometricSigma, std::sqrt(sums.photometric_squared / sums.photometric_inliers));
      Vector6d xi;
      bool degenerate = false;
      if (sums.icp_inliers + sums.photometric_inliers < 6) break;  // this level cannot say anything
      if (!SolveStep(sums, &xi, &degenerate)) {
        solver_failed = true;
        break;
      }
      prediction_from_frame = Exp(xi) * prediction_from_frame;
      if (xi.head<3>().norm() < kMinTranslationStep && xi.tail<3>().norm() < kMinRotationStep) break;
    }
  }
  result.world_from_camera = Rigid(prediction.world_from_camera * prediction_from_frame);

  // The checks, on level 0 at the final estimate.
  const NormalEquations final_sums = Accumulate(
      MakePass(frame.levels[0], prediction.levels[0], workspace, 0, prediction_from_frame, options, sigma),
      options.num_threads, &workspace);
  result.icp_inliers = final_sums.icp_inliers;
  result.inlier_ratio =
      final_sums.depth_pixels > 0 ? static_cast<double>(final_sums.icp_inliers) / final_sums.depth_pixels : 0.0;
  result.icp_rmse_m =
      final_sums.icp_inliers > 0 ? std::sqrt(final_sums.icp_squared_m2 / final_sums.icp_inliers) : 0.0;
  result.photometric_inliers = final_sums.photometric_inliers;
  result.photometric_rmse = final_sums.photometric_inliers > 0
                                ? std::sqrt(final_sums.photometric_squared / final_sums.photometric_inliers)
                                : 0.0;
  const Eigen::Isometry3d motion = initial_guess.inverse() * result.world_from_camera;
  const double translation_m = motion.translation().norm();
  const double rotation_deg = Eigen::AngleAxisd(motion.linear()).angle() * 180.0 / kPi;

  Vector6d unused;
  bool degenerate = false;
  const bool solvable = final_sums.icp_inliers + final_sums.photometric_inliers >= 6 &&
                        SolveStep(final_sums, &unused, &degenerate);
  if (final_sums.depth_pixels == 0) {
    result.failure = "no depth in the frame";
  } else if (solver_failed || !result.world_from_camera.matrix().allFinite()) {
    result.failure = "degenerate system (the solver failed)";
  } else if (result.inlier_ratio < options.min_inlier_ratio) {
    result.failure = fmt::format("inlier ratio {:.3f} < {:.3f}", result.inlier_ratio, options.min_inlier_ratio);
  } else if (!solvable || degenerate) {
    result.failure = "degenerate system (the data does not constrain all six degrees of freedom)";
  } else if (result.icp_rmse_m > options.max_icp_rmse_m) {
    result.failure = fmt::format("icp rmse {:.1f} mm > {:.1f} mm", 1e3 * result.icp_rmse_m, 1e3 * options.max_icp_rmse_m);
  } else if (translation_m > options.max_translation_m) {
    result.failure = fmt::format("translation {:.3f} m from the initial guess > {:.3f} m", translation_m,
                                 options.max_translation_m);
  } else if (rotation_deg > options.max_rotation_deg) {
    result.failure = fmt::format("rotation {:.1f} deg from the initial guess > {:.1f} deg", rotation_deg,
                                 options.max_rotation_deg);
  } else {
    result.ok = true;
  }
  return result;
}

}  // namespace hdrslam
