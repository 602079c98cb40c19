// Frame-to-model tracking (section 4.3, ElasticFusion's formulation): the frame's vertices are moved into the
// prediction's camera by the pose estimate and compared there with the predicted surface (point-to-plane ICP)
// and with the predicted log radiance (photometric term), coarse to fine, one 6x6 Gauss-Newton system per
// iteration accumulated over rows in parallel.
#include "hdrslam/slam/tracking.h"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

constexpr double kPi = 3.14159265358979323846;
// The robust scale sigma of the photometric residual: the RMS of the previous iteration's inliers.
constexpr double kMinPhotometricSigma = 0.01;      // stops; its floor (noise-free input)
constexpr double kInitialPhotometricSigma = 0.25;  // stops; before any residual was measured
constexpr double kHuberK = 1.345;                  // Huber threshold in sigma (95% efficiency for Gaussian noise)
// An eigenvalue of A below this fraction of the largest marks a direction the data does not constrain.
constexpr double kMinRelativeEigenvalue = 1e-7;
// Converged when an increment moves less than this (metres, radians).
constexpr double kMinStep = 1e-7;

// The sums of one row (or of the whole image): the upper triangle of A = sum w J^T J, b = sum w J^T r, and the
// statistics the failure checks and the robust scale need.
struct NormalEquations {
  double ata[21] = {};
  double atb[6] = {};
  double icp_squared_m2 = 0.0;
  double photometric_squared = 0.0;
  int icp_inliers = 0;
  int photometric_inliers = 0;
  int depth_pixels = 0;

  void operator+=(const NormalEquations& other) {
    for (int k = 0; k < 21; ++k) ata[k] += other.ata[k];
    for (int i = 0; i < 6; ++i) atb[i] += other.atb[i];
    icp_squared_m2 += other.icp_squared_m2;
    photometric_squared += other.photometric_squared;
    icp_inliers += other.icp_inliers;
    photometric_inliers += other.photometric_inliers;
    depth_pixels += other.depth_pixels;
  }
  Matrix6d A() const {
    Matrix6d a;
    int k = 0;
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j) a(i, j) = a(j, i) = ata[k++];
    return a;
  }
  Vector6d b() const { return Eigen::Map<const Vector6d>(atb); }
};

// Scratch buffers reused from call to call on the same thread (no allocation per frame once warm).
struct Workspace {
  std::array<cv::Mat, kPyramidLevels> photometric;      // CV_32FC3: smoothed predicted I, dI/du, dI/dv
  std::array<cv::Mat, kPyramidLevels> frame_intensity;  // CV_32F: smoothed frame intensity
  cv::Mat smoothed, scratch;                            // CV_32F
  std::vector<NormalEquations> rows;
};

Workspace& ThreadWorkspace() {
  thread_local Workspace workspace;
  return workspace;
}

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

// Everything one pass over a level needs; the pose is prediction_from_frame (the frame's camera into the
// prediction's camera).
struct Pass {
  const FrameLevel* frame = nullptr;
  const PredictedLevel* prediction = nullptr;
  const cv::Mat* photometric = nullptr;      // null: geometry only
  const cv::Mat* frame_intensity = nullptr;  // smoothed, with `photometric`
  Eigen::Matrix3f rotation;
  Eigen::Vector3f translation;
  float max_distance2_m2 = 0.0f;
  float min_normal_cos = 0.0f;
  float max_photometric_residual = 0.0f;
  float icp_weight2 = 0.0f;  // w^2 of A = A_rgb + w^2 A_icp
  float sigma = 1.0f;        // robust scale of the photometric residual (stops): sets the Huber threshold
};

// acc += w [J r]^T [J r], upper triangle of the 7x7 (28 entries: 21 of A, 6 of b, r^2 unused), unrolled.
inline void AddWeighted(const float (&jr)[7], float weight, float (&acc)[28]) {
  int entry = 0;
#pragma GCC unroll 7
  for (int i = 0; i < 7; ++i) {
    const float wi = weight * jr[i];
#pragma GCC unroll 7
    for (int j = i; j < 7; ++j) acc[entry++] += wi * jr[j];
  }
}

// A row's sums in single precision (at most a few hundred terms); the row total goes to double before rows are
// added.
void AccumulateRow(const Pass& pass, int y, NormalEquations* sums) {
  float acc[28] = {};
  float jr[7];
  float icp_squared_m2 = 0.0f, photometric_squared = 0.0f;
  int icp_inliers = 0, photometric_inliers = 0, depth_pixels = 0;
  const FrameLevel& frame = *pass.frame;
  const PredictedLevel& prediction = *pass.prediction;
  const Intrinsics& k = prediction.intrinsics;
  const cv::Vec3f* vertex = frame.vertex.ptr<cv::Vec3f>(y);
  const cv::Vec3f* normal = frame.normal.ptr<cv::Vec3f>(y);
  const float* intensity = pass.photometric ? pass.frame_intensity->ptr<float>(y) : nullptr;
  const Eigen::Matrix3f& r = pass.rotation;
  const Eigen::Vector3f& t = pass.translation;
  const float huber = static_cast<float>(kHuberK) * pass.sigma;
  for (int x = 0; x < frame.vertex.cols; ++x) {
    const Eigen::Vector3f p(vertex[x][0], vertex[x][1], vertex[x][2]);
    if (!(p.z() > 0.0f)) continue;
    ++depth_pixels;
    const Eigen::Vector3f q = r * p + t;
    if (!(q.z() > 0.0f)) continue;
    const float inv_z = 1.0f / q.z();
    const float u = k.fx * q.x() * inv_z + k.cx, v = k.fy * q.y() * inv_z + k.cy;
    if (!k.Contains(u, v)) continue;
    // Projective association: the predicted pixel the point falls into.
    const int ui = static_cast<int>(u + 0.5f), vi = static_cast<int>(v + 0.5f);
    const cv::Vec3f& pv = prediction.vertex.at<cv::Vec3f>(vi, ui);
    if (!(pv[2] > 0.0f)) continue;
    const Eigen::Vector3f predicted(pv[0], pv[1], pv[2]);
    const Eigen::Vector3f d = q - predicted;
    if (d.squaredNorm() > pass.max_distance2_m2) continue;  // also the occlusion test of the photometric term

    // ICP, point to plane: r = n . (q - v), J = [n^T, (q x n)^T] for q <- exp(xi) q.
    const cv::Vec3f& pn = prediction.normal.at<cv::Vec3f>(vi, ui);
    const Eigen::Vector3f n(pn[0], pn[1], pn[2]);
    const Eigen::Vector3f frame_normal = r * Eigen::Vector3f(normal[x][0], normal[x][1], normal[x][2]);
    if (n.dot(frame_normal) >= pass.min_normal_cos) {  // unknown normals (0) never pass: min_normal_cos > 0
      const float residual = n.dot(d);
      const Eigen::Vector3f qxn = q.cross(n);
      jr[0] = n.x(), jr[1] = n.y(), jr[2] = n.z(), jr[3] = qxn.x(), jr[4] = qxn.y(), jr[5] = qxn.z();
      jr[6] = residual;
      AddWeighted(jr, pass.icp_weight2, acc);
      icp_squared_m2 += residual * residual;
      ++icp_inliers;
    }

    // Photometric: r = I_pred(pi(q)) - I_frame, bilinear at the warped position; J = grad I . dpi/dq . [I, -[q]x].
    if (pass.photometric == nullptr || std::isnan(intensity[x])) continue;
    const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
    if (x0 < 0 || y0 < 0 || x0 + 1 >= k.width || y0 + 1 >= k.height) continue;
    const float a = u - x0, b = v - y0;
    const cv::Vec3f* top = pass.photometric->ptr<cv::Vec3f>(y0) + x0;
    const cv::Vec3f* bottom = pass.photometric->ptr<cv::Vec3f>(y0 + 1) + x0;
    const cv::Vec3f s = (1 - b) * ((1 - a) * top[0] + a * top[1]) + b * ((1 - a) * bottom[0] + a * bottom[1]);
    if (std::isnan(s[0] + s[1] + s[2])) continue;  // saturated or empty pixels nearby
    const float residual = s[0] - intensity[x];
    const float abs_residual = std::abs(residual);
    if (abs_residual > pass.max_photometric_residual) continue;
    // grad I (per pixel) times the projection's Jacobian: the intensity change per metre of q.
    const float gu = s[1] * k.fx * inv_z, gv = s[2] * k.fy * inv_z;
    const Eigen::Vector3f g(gu, gv, -(gu * q.x() + gv * q.y()) * inv_z);
    const Eigen::Vector3f qxg = q.cross(g);
    // Stops, Huber-weighted beyond kHuberK sigma.
    const float robust = abs_residual <= huber ? 1.0f : huber / abs_residual;
    jr[0] = g.x(), jr[1] = g.y(), jr[2] = g.z(), jr[3] = qxg.x(), jr[4] = qxg.y(), jr[5] = qxg.z();
    jr[6] = residual;
    AddWeighted(jr, robust, acc);
    photometric_squared += residual * residual;
    ++photometric_inliers;
  }
  int entry = 0, a_entry = 0;
  for (int i = 0; i < 7; ++i)
    for (int j = i; j < 7; ++j, ++entry) {
      if (j == 6) {
        if (i < 6) sums->atb[i] = acc[entry];
      } else {
        sums->ata[a_entry++] = acc[entry];
      }
    }
  sums->icp_squared_m2 = icp_squared_m2;
  sums->photometric_squared = photometric_squared;
  sums->icp_inliers = icp_inliers;
  sums->photometric_inliers = photometric_inliers;
  sums->depth_pixels = depth_pixels;
}

// One pass over a level: per-row sums in parallel, reduced in row order (the same result for any thread count).
NormalEquations Accumulate(const Pass& pass, int num_threads, Workspace* workspace) {
  const int rows = pass.frame->vertex.rows;
  workspace->rows.resize(static_cast<std::size_t>(rows));
  ParallelFor(0, static_cast<std::size_t>(rows), [&](std::size_t y) {
    workspace->rows[y] = NormalEquations{};
    AccumulateRow(pass, static_cast<int>(y), &workspace->rows[y]);
  }, num_threads);
  NormalEquations total;
  for (int y = 0; y < rows; ++y) total += workspace->rows[static_cast<std::size_t>(y)];
  return total;
}

// se(3) exponential: xi = (upsilon, omega), translation first.
Eigen::Isometry3d Exp(const Vector6d& xi) {
  const Eigen::Vector3d upsilon = xi.head<3>(), omega = xi.tail<3>();
  const double theta = omega.norm();
  Eigen::Matrix3d omega_hat;
  omega_hat << 0, -omega.z(), omega.y(), omega.z(), 0, -omega.x(), -omega.y(), omega.x(), 0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d v = Eigen::Matrix3d::Identity();
  if (theta < 1e-8) {
    rotation += omega_hat;
    v += 0.5 * omega_hat;
  } else {
    rotation = Eigen::AngleAxisd(theta, omega / theta).toRotationMatrix();
    const double theta2 = theta * theta;
    v += (1.0 - std::cos(theta)) / theta2 * omega_hat + (theta - std::sin(theta)) / (theta2 * theta) * omega_hat * omega_hat;
  }
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = rotation;
  out.translation() = v * upsilon;
  return out;
}

// The rigid transform nearest to `pose` (its linear part projected onto SO(3) by the polar decomposition).
// TrackFrame composes its start, prediction_from_frame = P^-1 G, with Isometry3d's inverse (the transpose), and
// its result is P (P^-1 G): where the caller feeds the last result back as both P and G (the pipeline does, every
// frame), a non-rigid part S of that pose returns as P^T P ~ I + 2S and the result carries ~3S. Left alone,
// rounding error tripled frame after frame and scaled the pose by ~1e-4 (mm at 3 m) after ~30 frames, then
// tracking diverged within 3 frames.
Eigen::Isometry3d Rigid(const Eigen::Isometry3d& pose) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(pose.linear(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  if ((u * svd.matrixV().transpose()).determinant() < 0.0) u.col(2) = -u.col(2);
  Eigen::Isometry3d rigid = Eigen::Isometry3d::Identity();
  rigid.linear() = u * svd.matrixV().transpose();
  rigid.translation() = pose.translation();
  return rigid;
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
  if (options.use_photometric) {
    pass.photometric = &workspace.photometric[level];
    pass.frame_intensity = &workspace.frame_intensity[level];
  }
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
  HDRSLAM_CHECK(std::isfinite(icp_weight) && icp_weight >= 0.0, "TrackingOptions.icp_weight = {} must be >= 0",
                icp_weight);
  HDRSLAM_CHECK(std::isfinite(max_point_distance_m) && max_point_distance_m > 0.0,
                "TrackingOptions.max_point_distance_m = {} must be > 0", max_point_distance_m);
  HDRSLAM_CHECK(max_normal_angle_deg > 0.0 && max_normal_angle_deg < 90.0,
                "TrackingOptions.max_normal_angle_deg = {} must lie in (0, 90)", max_normal_angle_deg);
  HDRSLAM_CHECK(std::isfinite(max_photometric_residual) && max_photometric_residual > 0.0,
                "TrackingOptions.max_photometric_residual = {} must be > 0", max_photometric_residual);
  HDRSLAM_CHECK(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0,
                "TrackingOptions.min_inlier_ratio = {} must lie in [0, 1]", min_inlier_ratio);
  HDRSLAM_CHECK(max_icp_rmse_m > 0.0, "TrackingOptions.max_icp_rmse_m = {} must be > 0", max_icp_rmse_m);
  HDRSLAM_CHECK(max_translation_m > 0.0, "TrackingOptions.max_translation_m = {} must be > 0", max_translation_m);
  HDRSLAM_CHECK(max_rotation_deg > 0.0, "TrackingOptions.max_rotation_deg = {} must be > 0", max_rotation_deg);
  HDRSLAM_CHECK(num_threads >= 0, "TrackingOptions.num_threads = {} must be >= 0", num_threads);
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

TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options) {
  options.Check();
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

  Workspace& workspace = ThreadWorkspace();
  if (options.use_photometric)
    for (int level = 0; level < kPyramidLevels; ++level) {
      Smooth(prediction.levels[level].intensity, options.num_threads, &workspace.scratch, &workspace.smoothed);
      PhotometricImage(workspace.smoothed, options.num_threads, &workspace.photometric[level]);
      Smooth(frame.levels[level].intensity, options.num_threads, &workspace.scratch,
             &workspace.frame_intensity[level]);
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
      if (xi.head<3>().norm() < kMinStep && xi.tail<3>().norm() < kMinStep) break;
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
