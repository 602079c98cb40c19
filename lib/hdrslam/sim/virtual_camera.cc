// The virtual camera's sensor model: eq. (1) run forward with shot and read noise, and a Kinect-like depth
// sensor. Noise streams are seeded per row, so images do not depend on the thread count.
#include "hdrslam/sim/virtual_camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/sim/seeds.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

// Below this mean the Poisson draw is exact; above it the Gaussian with the same variance is used (its skew
// 1/sqrt(mean) is then < 0.2 and invisible after 8-bit quantisation).
constexpr double kExactPoissonBelow = 30.0;

// Knuth's multiplication method: exact, about mean + 1 uniforms.
int SmallPoisson(double mean, std::mt19937_64& rng, std::uniform_real_distribution<double>& uniform) {
  const double limit = std::exp(-mean);
  int k = 0;
  double product = uniform(rng);
  while (product > limit) {
    ++k;
    product *= uniform(rng);
  }
  return k;
}

void CheckChannel(int channel) {
  HDRSLAM_CHECK(channel >= 0 && channel < 3, "sensor response: channel must be 0, 1 or 2 (got {})", channel);
}

}  // namespace

// ------------------------------------------------------------------------------------------ SensorResponse
SensorResponse SensorResponse::FromModel(const CameraResponseModel& model) {
  SensorResponse response;
  response.model_ = model;
  return response;
}

SensorResponse SensorResponse::FromInverse(const InverseResponse& inverse) {
  SensorResponse response;
  response.inverse_ = inverse;
  return response;
}

double SensorResponse::Forward(int channel, double x) const {
  CheckChannel(channel);
  if (!(x > 0.0)) x = 0.0;  // negative and NaN exposures collect nothing
  if (model_) return std::clamp(model_->channels[channel].Forward(x), 0.0, 1.0);
  HDRSLAM_CHECK(inverse_.has_value(), "sensor response: empty (use FromModel or FromInverse)");
  // Invert the table U (non-decreasing) piecewise-linearly in x: between the levels i, j = i + 1 with
  // U(i) < x <= U(j). On a flat step U(i) = ... = U(k) the exposure U(i) maps to the step's lowest level.
  const auto& u = inverse_->channel(channel);
  if (x <= u.front()) return 0.0;
  if (x > u.back()) return 1.0;
  const auto j = static_cast<int>(std::lower_bound(u.begin(), u.end(), x) - u.begin());  // u[j-1] < x <= u[j]
  const double level = (j - 1) + (x - u[j - 1]) / (u[j] - u[j - 1]);
  return level / 255.0;
}

InverseResponse SensorResponse::ToInverseResponse() const {
  if (model_) return model_->ToInverseResponse();
  HDRSLAM_CHECK(inverse_.has_value(), "sensor response: empty (use FromModel or FromInverse)");
  return *inverse_;
}

double SensorResponse::ExposureForLevel(int channel, double level) const {
  CheckChannel(channel);
  HDRSLAM_CHECK(std::isfinite(level), "sensor response: level must be finite (got {})", level);
  level = std::clamp(level, 0.0, 255.0);
  if (model_) return model_->channels[channel].Inverse(level / 255.0);
  HDRSLAM_CHECK(inverse_.has_value(), "sensor response: empty (use FromModel or FromInverse)");
  const auto& u = inverse_->channel(channel);
  const int i = std::min(static_cast<int>(level), InverseResponse::kLevels - 2);
  const double fraction = level - i;
  return u[i] + fraction * (u[i + 1] - u[i]);
}

// ------------------------------------------------------------------------------------------ options
bool SensorNoiseOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(SensorNoiseOptions, electrons_at_unit, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(SensorNoiseOptions, read_noise_electrons, 0);
  return true;
}

bool DepthNoiseOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GE(DepthNoiseOptions, min_range_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(DepthNoiseOptions, max_range_m, min_range_m);
  HDRSLAM_CHECK_OPTION_FINITE_GE(DepthNoiseOptions, sigma_base_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(DepthNoiseOptions, sigma_quadratic_per_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE(DepthNoiseOptions, sigma_offset_m);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(DepthNoiseOptions, max_incidence_deg, 0, 90);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(DepthNoiseOptions, dropout_probability, 0, 1);
  return true;
}

bool ExposureLimits::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(ExposureLimits, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(ExposureLimits, max_exposure_ms, min_exposure_ms);
  HDRSLAM_CHECK_OPTION_FINITE_GT(ExposureLimits, min_gain, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(ExposureLimits, max_gain, min_gain);
  return true;
}

bool MotionBlurOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(MotionBlurOptions, subframe_ms, 0);
  HDRSLAM_CHECK_OPTION_IN(MotionBlurOptions, max_subframes, 1, 256);
  return true;
}

bool VirtualCameraOptions::Check() const {
  camera.Check();
  limits.Check();
  noise.Check();
  depth.Check();
  motion_blur.Check();
  for (const Blackout& blackout : blackouts)
    HDRSLAM_CHECK(std::isfinite(blackout.start_s) && blackout.start_s >= 0.0 && std::isfinite(blackout.duration_s) &&
                      blackout.duration_s > 0.0,
                  "VirtualCameraOptions.blackouts: the start {} s must be >= 0 and the duration {} s > 0",
                  blackout.start_s, blackout.duration_s);
  // `render` is checked by the ViewRenderer it configures.
  return true;
}

// ------------------------------------------------------------------------------------------ image formation
std::uint64_t ShotSeed(std::uint64_t seed, double timestamp, double exposure_ms, int stream) {
  std::uint64_t mixed = MixSeed(seed, SeedBits(timestamp));
  mixed = MixSeed(mixed, SeedBits(exposure_ms));
  return MixSeed(mixed, static_cast<std::uint64_t>(static_cast<std::int64_t>(stream)));
}

cv::Mat FormColourImage(const cv::Mat& radiance, double exposure_ms, double gain, const SensorResponse& response,
                        const VignettingMap& vignetting, const SensorNoiseOptions& noise, std::uint64_t seed,
                        int num_threads) {
  HDRSLAM_CHECK(!radiance.empty() && radiance.type() == CV_32FC3, "colour image: radiance must be CV_32FC3");
  HDRSLAM_CHECK(std::isfinite(exposure_ms) && exposure_ms > 0.0,
                "colour image: exposure_ms must be finite and > 0 (got {})", exposure_ms);
  HDRSLAM_CHECK(std::isfinite(gain) && gain > 0.0, "colour image: gain must be finite and > 0 (got {})", gain);
  HDRSLAM_CHECK(vignetting.empty() || (vignetting.width() == radiance.cols && vignetting.height() == radiance.rows),
                "colour image: vignetting map is {}x{} but the radiance is {}x{}", vignetting.width(),
                vignetting.height(), radiance.cols, radiance.rows);
  noise.Check();

  cv::Mat image(radiance.rows, radiance.cols, CV_8UC3);
  const double read_variance = noise.read_noise_electrons * noise.read_noise_electrons;
  // round(255 f(x)) = k exactly when x lies in [f^-1((k - 0.5) / 255), f^-1((k + 0.5) / 255)): the level is the
  // number of these thresholds at or below x, found by bisection instead of evaluating f per sample.
  std::array<std::array<double, 255>, 3> thresholds;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 255; ++k) thresholds[c][k] = response.ExposureForLevel(c, k + 0.5);
  ParallelFor(
      0, static_cast<std::size_t>(radiance.rows),
      [&](std::size_t row_index) {
        const int row = static_cast<int>(row_index);
        std::mt19937_64 rng(MixSeed(seed, row_index));
        std::normal_distribution<double> normal(0.0, 1.0);
        std::uniform_real_distribution<double> uniform(0.0, 1.0);
        const auto* in = radiance.ptr<cv::Vec3f>(row);
        const auto* factors = vignetting.empty() ? nullptr : vignetting.factors().ptr<cv::Vec3f>(row);
        auto* out = image.ptr<cv::Vec3b>(row);
        for (int col = 0; col < radiance.cols; ++col) {
          for (int c = 0; c < 3; ++c) {
            const double l = in[col][c] > 0.0f ? in[col][c] : 0.0;  // NaN and negative radiance: nothing
            const double v = factors ? factors[col][c] : 1.0;
            // Eq. (1): x = g t V L; the sensor counts t V L electrons_at_unit electrons before the gain.
            double x = gain * exposure_ms * v * l;
            if (noise.enabled) {
              const double electrons = exposure_ms * v * l * noise.electrons_at_unit;
              const double gaussian = normal(rng);  // drawn for every sample: streams stay aligned
              double noisy = electrons;
              if (!std::isfinite(electrons)) {
                // Infinite radiance saturates; no noise to add.
              } else if (electrons < kExactPoissonBelow) {
                noisy = SmallPoisson(electrons, rng, uniform) + noise.read_noise_electrons * gaussian;
              } else {
                noisy = electrons + std::sqrt(electrons + read_variance) * gaussian;
              }
              x = gain * noisy / noise.electrons_at_unit;
            }
            const auto& t = thresholds[c];
            out[col][c] = static_cast<std::uint8_t>(std::upper_bound(t.begin(), t.end(), x) - t.begin());
          }
        }
      },
      num_threads);
  return image;
}

double DepthSigma(const DepthNoiseOptions& noise, double depth_m) {
  const double d = depth_m - noise.sigma_offset_m;
  return noise.sigma_base_m + noise.sigma_quadratic_per_m * d * d;
}

cv::Mat FormDepthImage(const RenderedView& view, const CameraInfo& camera, const DepthNoiseOptions& noise,
                       std::uint64_t seed, int num_threads) {
  camera.Check();
  noise.Check();
  HDRSLAM_CHECK(!view.depth_m.empty() && view.depth_m.type() == CV_32F, "depth image: depth_m must be CV_32F");
  HDRSLAM_CHECK(view.depth_m.cols == camera.width && view.depth_m.rows == camera.height,
                "depth image: the render is {}x{} but the camera {}x{}", view.depth_m.cols, view.depth_m.rows,
                camera.width, camera.height);
  HDRSLAM_CHECK(!noise.enabled || (view.normal.type() == CV_32FC3 && view.normal.size() == view.depth_m.size()),
                "depth image: normal must be CV_32FC3 of the depth's size");

  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  const double min_cos_incidence = std::cos(noise.max_incidence_deg * std::numbers::pi / 180.0);
  cv::Mat depth(view.depth_m.rows, view.depth_m.cols, CV_16U, cv::Scalar(0));
  ParallelFor(
      0, static_cast<std::size_t>(depth.rows),
      [&](std::size_t row_index) {
        const int row = static_cast<int>(row_index);
        std::mt19937_64 rng(MixSeed(seed, row_index));
        std::normal_distribution<double> normal(0.0, 1.0);
        std::uniform_real_distribution<double> uniform(0.0, 1.0);
        const float* z_row = view.depth_m.ptr<float>(row);
        const cv::Vec3f* n_row = noise.enabled ? view.normal.ptr<cv::Vec3f>(row) : nullptr;
        auto* out = depth.ptr<std::uint16_t>(row);
        for (int col = 0; col < depth.cols; ++col) {
          // Both numbers drawn for every pixel, so a pixel's noise does not depend on its neighbours' holes.
          const double dropout = noise.enabled ? uniform(rng) : 0.0;
          const double gaussian = noise.enabled ? normal(rng) : 0.0;
          double z = z_row[col];
          if (!(z > 0.0) || !std::isfinite(z)) continue;  // no surface
          if (noise.enabled) {
            if (z < noise.min_range_m || z > noise.max_range_m || dropout < noise.dropout_probability) continue;
            // The viewing ray last: undistorting it is the expensive step.
            const Eigen::Vector3d n(n_row[col][0], n_row[col][1], n_row[col][2]);
            const double n_norm = n.norm();
            if (!(n_norm > 0.5)) continue;
            const Eigen::Vector3d ray = pinhole.Backproject(col, row, 1.0).normalized();
            if (std::abs(n.dot(ray)) / n_norm < min_cos_incidence) continue;
            z += DepthSigma(noise, z) * gaussian;
          }
          const long value = std::lround(z * camera.depth_scale);
          if (value > 0 && value <= 65535) out[col] = static_cast<std::uint16_t>(value);
        }
      },
      num_threads);
  return depth;
}

}  // namespace hdrslam
