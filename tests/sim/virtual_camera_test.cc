// The sensor model is the ground truth of the calibration and SLAM benchmarks: its images must have exactly
// the mean, noise and saturation that eq. (1) and the noise options predict, and the depth sensor the noise
// model of Nguyen et al. 2012 with its holes. Statistical checks use tolerances from the sample counts.
#include "hdrslam/sim/virtual_camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/sim/flat_field.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
using ::testing::HasSubstr;
using testing::ErrorOf;

constexpr int kWidth = 200, kHeight = 100;  // 20000 samples per channel

CameraResponseModel LinearModel(double a = 1.0) {
  CameraResponseModel model;
  for (auto& curve : model.channels) {
    curve.shape = ResponseShape::kLinear;
    curve.a = a;
  }
  return model;
}

cv::Mat Uniform(cv::Vec3f radiance, int width = kWidth, int height = kHeight) {
  return cv::Mat(height, width, CV_32FC3, cv::Scalar(radiance[0], radiance[1], radiance[2]));
}

struct Moments {
  double mean = 0.0;
  double variance = 0.0;
  double count = 0.0;
};

Moments LevelMoments(const cv::Mat& image, int channel) {
  Moments m;
  double sum = 0.0, sum_sq = 0.0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const double v = image.at<cv::Vec3b>(y, x)[channel];
      sum += v;
      sum_sq += v * v;
    }
  m.count = static_cast<double>(image.total());
  m.mean = sum / m.count;
  m.variance = (sum_sq - m.count * m.mean * m.mean) / (m.count - 1.0);
  return m;
}

// Level statistics predicted for a linear response (y = x) far from the clipping ends: mean 255 x, variance
// (255 sigma_x)^2 + 1/12 (the rounding), sigma_x = gain sqrt(electrons + read^2) / electrons_at_unit.
void ExpectShotAndReadNoise(const cv::Mat& image, int channel, double x, double gain,
                            const SensorNoiseOptions& noise) {
  const double electrons = x / gain * noise.electrons_at_unit;
  const double sigma_x = gain * std::sqrt(electrons + noise.read_noise_electrons * noise.read_noise_electrons) /
                         noise.electrons_at_unit;
  const double variance = std::pow(255.0 * sigma_x, 2) + 1.0 / 12.0;
  const Moments m = LevelMoments(image, channel);
  // Four standard errors: of the mean sqrt(var / n), of the variance var sqrt(2 / (n - 1)) (near-Gaussian).
  EXPECT_NEAR(m.mean, 255.0 * x, 4.0 * std::sqrt(variance / m.count)) << "channel " << channel;
  EXPECT_NEAR(m.variance, variance, 4.0 * variance * std::sqrt(2.0 / (m.count - 1.0))) << "channel " << channel;
}

// ------------------------------------------------------------------------------------------ colour
TEST(FormColourImage, MeanAndVarianceMatchShotPlusReadNoise) {
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  SensorNoiseOptions noise;  // 2000 e- at x = 1, 4 e- read noise
  const cv::Vec3f radiance(0.02f, 0.05f, 0.08f);
  const double exposure_ms = 10.0;
  const cv::Mat image = FormColourImage(Uniform(radiance), exposure_ms, 1.0, response, {}, noise, 7);
  for (int c = 0; c < 3; ++c) ExpectShotAndReadNoise(image, c, exposure_ms * radiance[c], 1.0, noise);
}

TEST(FormColourImage, GainAmplifiesTheNoiseOfFewerElectrons) {
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  SensorNoiseOptions noise;
  noise.read_noise_electrons = 10.0;
  const cv::Vec3f radiance(0.05f, 0.05f, 0.05f);
  double previous_variance = 0.0;
  for (double gain : {1.0, 2.0, 4.0, 8.0}) {
    SCOPED_TRACE(gain);
    // The same mean level (x = 0.4) from a shorter exposure: fewer electrons, amplified.
    const double exposure_ms = 0.4 / (gain * radiance[0]);
    const cv::Mat image = FormColourImage(Uniform(radiance), exposure_ms, gain, response, {}, noise, 11);
    ExpectShotAndReadNoise(image, 1, 0.4, gain, noise);
    const double variance = LevelMoments(image, 1).variance;
    EXPECT_GT(variance, 1.8 * previous_variance);  // at least ~2x per doubling of the gain
    previous_variance = variance;
  }
}

TEST(FormColourImage, FewElectronsArePoissonDistributed) {
  // 255 levels per 255 electrons x gain 1: the level is the electron count, Poisson(3) without read noise.
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  SensorNoiseOptions noise;
  noise.electrons_at_unit = 255.0;
  noise.read_noise_electrons = 0.0;
  const double mean_electrons = 3.0;
  const cv::Mat image = FormColourImage(Uniform(cv::Vec3f::all(float(mean_electrons / 255.0))), 1.0, 1.0, response,
                                        {}, noise, 3);
  std::array<double, 8> histogram{};
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        const int level = image.at<cv::Vec3b>(y, x)[c];
        if (level < 8) histogram[level] += 1.0;
      }
  const double n = 3.0 * image.total();
  double pmf = std::exp(-mean_electrons);
  for (int k = 0; k < 8; ++k) {
    EXPECT_NEAR(histogram[k] / n, pmf, 4.0 * std::sqrt(pmf * (1.0 - pmf) / n)) << "P(" << k << ")";
    pmf *= mean_electrons / (k + 1);
  }
}

TEST(FormColourImage, SaturatesAtBothEnds) {
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  SensorNoiseOptions noise;
  noise.read_noise_electrons = 0.0;
  // x = 2 and x = 1e6 clip at 255; no light gives 0 (no dark current, no read noise here).
  cv::Mat radiance = Uniform({0.2f, 1e5f, 0.0f});
  const cv::Mat image = FormColourImage(radiance, 10.0, 1.0, response, {}, noise, 5);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      ASSERT_EQ(image.at<cv::Vec3b>(y, x), cv::Vec3b(255, 255, 0)) << x << "," << y;
    }
  // With read noise, negative electron counts clip at 0: a dark pixel's level is round(max(0, N(0, s))),
  // s = 255 x 20 / 2000 levels, of mean sum_k k P(k - 1/2 <= s N < k + 1/2).
  noise.read_noise_electrons = 20.0;
  const cv::Mat dark = FormColourImage(Uniform({0.0f, 0.0f, 0.0f}), 10.0, 1.0, response, {}, noise, 5);
  const double sigma_levels = 255.0 * 20.0 / noise.electrons_at_unit;
  const auto upper_tail = [&](double level) { return 0.5 * std::erfc(level / (sigma_levels * std::sqrt(2.0))); };
  double expected_mean = 0.0;
  for (int k = 1; k < 40; ++k) expected_mean += k * (upper_tail(k - 0.5) - upper_tail(k + 0.5));
  for (int c = 0; c < 3; ++c) {
    const Moments m = LevelMoments(dark, c);
    EXPECT_NEAR(m.mean, expected_mean, 4.0 * std::sqrt(m.variance / m.count)) << "channel " << c;
  }
}

TEST(FormColourImage, NonFiniteAndNegativeRadiance) {
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  SensorNoiseOptions noise;
  noise.enabled = false;
  cv::Mat radiance = Uniform({0.04f, 0.04f, 0.04f}, 4, 1);
  radiance.at<cv::Vec3f>(0, 0) = {std::numeric_limits<float>::quiet_NaN(), -1.0f, 0.0f};
  radiance.at<cv::Vec3f>(0, 1) = {std::numeric_limits<float>::infinity(), 0.04f, 0.04f};
  const cv::Mat image = FormColourImage(radiance, 10.0, 1.0, response, {}, noise, 1);
  EXPECT_EQ(image.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(image.at<cv::Vec3b>(0, 1), cv::Vec3b(255, 102, 102));  // 255 x 0.4
  noise.enabled = true;
  const cv::Mat noisy = FormColourImage(radiance, 10.0, 1.0, response, {}, noise, 1);
  EXPECT_EQ(noisy.at<cv::Vec3b>(0, 1)[0], 255);
}

TEST(FormColourImage, WithoutNoiseIsEquationOneQuantised) {
  // Every pixel exactly round(255 f(g t V L)) through a non-linear curve and the built-in vignetting.
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  const SensorResponse response = SensorResponse::FromModel(model);
  const VignettingMap vignetting(MakeVignettingMap(kWidth, kHeight, VignettingShape{}));
  cv::Mat radiance(kHeight, kWidth, CV_32FC3);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      radiance.at<cv::Vec3f>(y, x) = cv::Vec3f(1e-3f * (x + 1), 2e-3f * (y + 1), 0.05f);
  SensorNoiseOptions noise;
  noise.enabled = false;
  const double exposure_ms = 7.0, gain = 1.5;
  const cv::Mat image = FormColourImage(radiance, exposure_ms, gain, response, vignetting, noise, 1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      for (int c = 0; c < 3; ++c) {
        const double xx = gain * exposure_ms * vignetting.at(x, y, c) * radiance.at<cv::Vec3f>(y, x)[c];
        ASSERT_EQ(image.at<cv::Vec3b>(y, x)[c], std::lround(255.0 * model.channels[c].Forward(xx)))
            << x << "," << y << "," << c;
      }
}

TEST(FormColourImage, VignettingDividesOut) {
  // A uniform radiance seen through V: the ratio of the mean levels of two regions is the ratio of their V.
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  cv::Mat factors(kHeight, kWidth, CV_32FC3, cv::Scalar(1.0, 1.0, 1.0));
  factors(cv::Rect(0, 0, kWidth / 2, kHeight)).setTo(cv::Scalar(0.45, 0.5, 0.55));
  const VignettingMap vignetting(factors);
  const SensorNoiseOptions noise;
  const cv::Mat image = FormColourImage(Uniform({0.08f, 0.08f, 0.08f}), 10.0, 1.0, response, vignetting, noise, 9);
  const cv::Mat dark = image(cv::Rect(0, 0, kWidth / 2, kHeight));
  const cv::Mat bright = image(cv::Rect(kWidth / 2, 0, kWidth / 2, kHeight));
  for (int c = 0; c < 3; ++c) {
    const Moments a = LevelMoments(dark, c), b = LevelMoments(bright, c);
    const double ratio = a.mean / b.mean;
    // Delta method: relative standard errors of the two means add in quadrature.
    const double se =
        ratio * std::sqrt(a.variance / (a.count * a.mean * a.mean) + b.variance / (b.count * b.mean * b.mean));
    EXPECT_NEAR(ratio, factors.at<cv::Vec3f>(0, 0)[c], 4.0 * se) << "channel " << c;
  }
  EXPECT_THAT(ErrorOf([&] {
                FormColourImage(Uniform({0.1f, 0.1f, 0.1f}, 10, 10), 1.0, 1.0, response, vignetting, noise, 1);
              }),
              HasSubstr("vignetting map is 200x100"));
}

TEST(FormColourImage, DeterministicAndIndependentOfTheThreadCount) {
  const SensorResponse response = SensorResponse::FromModel(BuiltinResponseModel("gamma-knee"));
  const SensorNoiseOptions noise;
  const cv::Mat radiance = Uniform({0.01f, 0.03f, 0.005f});
  const cv::Mat a = FormColourImage(radiance, 20.0, 2.0, response, {}, noise, 42, 1);
  for (int threads : {2, 3, 7}) {
    const cv::Mat b = FormColourImage(radiance, 20.0, 2.0, response, {}, noise, 42, threads);
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << threads << " threads";
  }
  const cv::Mat other = FormColourImage(radiance, 20.0, 2.0, response, {}, noise, 43, 1);
  EXPECT_GT(cv::norm(a, other, cv::NORM_L1), 0.3 * a.total());  // most pixels differ somewhere
}

TEST(FormColourImage, RejectsBadArguments) {
  const SensorResponse response = SensorResponse::FromModel(LinearModel());
  const SensorNoiseOptions noise;
  const cv::Mat radiance = Uniform({0.1f, 0.1f, 0.1f}, 4, 4);
  EXPECT_THAT(ErrorOf([&] { FormColourImage(radiance, 0.0, 1.0, response, {}, noise, 1); }), HasSubstr("exposure_ms"));
  EXPECT_THAT(ErrorOf([&] { FormColourImage(radiance, 1.0, -1.0, response, {}, noise, 1); }), HasSubstr("gain"));
  EXPECT_THAT(ErrorOf([&] { FormColourImage(cv::Mat(4, 4, CV_8UC3), 1.0, 1.0, response, {}, noise, 1); }),
              HasSubstr("CV_32FC3"));
  SensorNoiseOptions bad;
  bad.electrons_at_unit = 0.0;
  EXPECT_THAT(ErrorOf([&] { FormColourImage(radiance, 1.0, 1.0, response, {}, bad, 1); }),
              HasSubstr("electrons_at_unit"));
}

// ------------------------------------------------------------------------------------------ response
TEST(SensorResponse, InvertedTableAgreesWithTheModelWithinOneLevel) {
  for (const char* name : {"s-curve", "gamma-knee", "compressive", "srgb"}) {
    SCOPED_TRACE(name);
    const CameraResponseModel model = BuiltinResponseModel(name);
    const SensorResponse exact = SensorResponse::FromModel(model);
    const SensorResponse table = SensorResponse::FromInverse(model.ToInverseResponse());
    for (int c = 0; c < 3; ++c) {
      // The table is normalised to 1 at level 254: the same exposure is x / scale in its units.
      const double scale = model.channels[c].Inverse(254.0 / 255.0);
      for (int k = 0; k <= 400; ++k) {
        const double x = scale * std::pow(10.0, -4.0 + 4.5 * k / 400.0);
        const double expected = 255.0 * exact.Forward(c, x);
        const double got = 255.0 * table.Forward(c, x / scale);
        ASSERT_NEAR(got, expected, 1.0) << "channel " << c << " x " << x;
      }
    }
  }
}

TEST(SensorResponse, TableForwardInvertsTheLevelsAndHandlesFlatSteps) {
  InverseResponse::Table rows{};
  for (int i = 0; i < InverseResponse::kLevels; ++i) {
    rows[0][i] = std::pow(i / 254.0, 2.2);
    rows[1][i] = std::min(i, 200) / 254.0;                   // flat from 200 up (clipped sensor)
    rows[2][i] = i < 10 ? 0.0 : (i - 10) / 244.0;            // flat at the bottom (black level)
  }
  const InverseResponse inverse(rows, 1, 254);
  const SensorResponse response = SensorResponse::FromInverse(inverse);
  for (int i = 1; i < InverseResponse::kLevels; ++i) EXPECT_NEAR(255.0 * response.Forward(0, inverse(0, i)), i, 1e-9);
  // On a flat step the exposure maps to the lowest level of the step; above the table's top to 255.
  EXPECT_NEAR(255.0 * response.Forward(1, inverse(1, 200)), 200.0, 1e-9);
  EXPECT_EQ(response.Forward(1, 1.0), 1.0);
  EXPECT_EQ(response.Forward(2, 0.0), 0.0);
  EXPECT_NEAR(255.0 * response.Forward(2, 0.5 / 244.0), 10.5, 1e-9);
  EXPECT_EQ(response.Forward(0, -1.0), 0.0);
  EXPECT_EQ(response.Forward(0, std::nan("")), 0.0);
  // Monotone everywhere.
  for (int c = 0; c < 3; ++c) {
    double previous = 0.0;
    for (int k = 0; k <= 2000; ++k) {
      const double y = response.Forward(c, 1.2 * k / 2000.0);
      ASSERT_GE(y, previous);
      previous = y;
    }
  }
  EXPECT_EQ(response.ToInverseResponse().table(), inverse.table());
  EXPECT_THAT(ErrorOf([&] { response.Forward(3, 0.5); }), HasSubstr("channel"));
}

TEST(SensorResponse, ExposureForLevelIsTheInverse) {
  const SensorResponse model = SensorResponse::FromModel(BuiltinResponseModel("s-curve"));
  const SensorResponse table = SensorResponse::FromInverse(BuiltinResponseModel("srgb").ToInverseResponse());
  for (int c = 0; c < 3; ++c)
    for (double level : {1.0, 37.5, 128.0, 200.25, 254.0}) {
      EXPECT_NEAR(255.0 * model.Forward(c, model.ExposureForLevel(c, level)), level, 1e-9);
      EXPECT_NEAR(255.0 * table.Forward(c, table.ExposureForLevel(c, level)), level, 1e-9);
    }
  EXPECT_NEAR(table.ExposureForLevel(1, 254.0), 1.0, 1e-12);  // normalised at valid_max
}

TEST(SensorResponse, ModelToInverseResponseIsTheModelsTable) {
  const CameraResponseModel model = BuiltinResponseModel("compressive");
  EXPECT_EQ(SensorResponse::FromModel(model).ToInverseResponse().table(), model.ToInverseResponse().table());
}

// ------------------------------------------------------------------------------------------ depth
CameraInfo SmallCamera() {
  CameraInfo camera;
  camera.width = 160;
  camera.height = 120;
  camera.fx = camera.fy = 150.0;
  camera.cx = 79.5;
  camera.cy = 59.5;
  camera.depth_scale = 5000.0;
  return camera;
}

// A render of the plane {X : n . X = n . (0, 0, z0)} (n unit, facing the camera: n . (0, 0, 1) < 0).
RenderedView PlaneView(const CameraInfo& camera, double z0, const Eigen::Vector3d& normal) {
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  RenderedView view;
  view.depth_m = cv::Mat(camera.height, camera.width, CV_32F, cv::Scalar(0));
  view.normal = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0, 0, 0));
  view.radiance = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0.1, 0.1, 0.1));
  view.surface_id = cv::Mat(camera.height, camera.width, CV_32S, cv::Scalar(0));
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d ray = pinhole.Backproject(x, y, 1.0);  // z = 1
      const double denominator = normal.dot(ray);
      if (denominator >= 0.0) {
        view.surface_id.at<int>(y, x) = -1;
        continue;
      }
      view.depth_m.at<float>(y, x) = static_cast<float>(z0 * normal.z() / denominator);
      view.normal.at<cv::Vec3f>(y, x) = cv::Vec3f(float(normal.x()), float(normal.y()), float(normal.z()));
    }
  return view;
}

TEST(DepthSigma, IsTheNguyenModel) {
  const DepthNoiseOptions noise;
  EXPECT_DOUBLE_EQ(DepthSigma(noise, 0.4), 0.0012);
  EXPECT_NEAR(DepthSigma(noise, 1.4), 0.0012 + 0.0019, 1e-15);
  EXPECT_NEAR(DepthSigma(noise, 3.4), 0.0012 + 0.0019 * 9.0, 1e-15);
}

TEST(FormDepthImage, AxialNoiseOfAFrontoParallelPlane) {
  const CameraInfo camera = SmallCamera();
  DepthNoiseOptions noise;
  noise.dropout_probability = 0.0;
  const double q = 1.0 / camera.depth_scale;
  for (double z : {0.6, 1.5, 3.0, 4.5}) {
    SCOPED_TRACE(z);
    const cv::Mat depth = FormDepthImage(PlaneView(camera, z, {0, 0, -1}), camera, noise, 17);
    ASSERT_EQ(depth.type(), CV_16U);
    double sum = 0.0, sum_sq = 0.0, n = 0.0;
    for (int y = 0; y < depth.rows; ++y)
      for (int x = 0; x < depth.cols; ++x) {
        const int value = depth.at<std::uint16_t>(y, x);
        ASSERT_GT(value, 0) << "no holes expected at " << x << "," << y;
        const double error = value * q - z;
        sum += error;
        sum_sq += error * error;
        n += 1.0;
      }
    const double mean = sum / n;
    const double std_dev = std::sqrt((sum_sq - n * mean * mean) / (n - 1.0));
    const double expected = std::sqrt(std::pow(DepthSigma(noise, z), 2) + q * q / 12.0);
    EXPECT_NEAR(mean, 0.0, 4.0 * expected / std::sqrt(n));
    EXPECT_NEAR(std_dev, expected, 4.0 * expected / std::sqrt(2.0 * (n - 1.0)));
  }
}

TEST(FormDepthImage, WithoutNoiseIsTheQuantisedTruth) {
  const CameraInfo camera = SmallCamera();
  DepthNoiseOptions noise;
  noise.enabled = false;
  const RenderedView view = PlaneView(camera, 1.2345, Eigen::Vector3d(0.3, -0.2, -1.0).normalized());
  const cv::Mat depth = FormDepthImage(view, camera, noise, 1);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x)
      ASSERT_EQ(depth.at<std::uint16_t>(y, x), std::lround(view.depth_m.at<float>(y, x) * camera.depth_scale));
}

TEST(FormDepthImage, HolesOutOfRangeAndWhenSaturated) {
  const CameraInfo camera = SmallCamera();
  DepthNoiseOptions noise;
  noise.dropout_probability = 0.0;
  for (double z : {0.0, 0.3, 5.5}) {
    const cv::Mat depth = FormDepthImage(PlaneView(camera, z, {0, 0, -1}), camera, noise, 2);
    EXPECT_EQ(cv::countNonZero(depth), 0) << z;
  }
  // No surface stays a hole even when the range starts at 0 (the noise is not added to nothing).
  noise.min_range_m = 0.0;
  EXPECT_EQ(cv::countNonZero(FormDepthImage(PlaneView(camera, 0.0, {0, 0, -1}), camera, noise, 2)), 0);
  noise.min_range_m = 0.4;
  // Beyond 65535 / 5000 = 13.1 m not representable, a hole (also when the range would allow it; at 20 m the
  // noise sigma is 0.73 m, so no sample falls back below 13.1 m).
  noise.max_range_m = 30.0;
  EXPECT_EQ(cv::countNonZero(FormDepthImage(PlaneView(camera, 20.0, {0, 0, -1}), camera, noise, 2)), 0);
  noise.enabled = false;
  EXPECT_EQ(cv::countNonZero(FormDepthImage(PlaneView(camera, 14.0, {0, 0, -1}), camera, noise, 2)), 0);
  EXPECT_EQ(cv::countNonZero(FormDepthImage(PlaneView(camera, 12.0, {0, 0, -1}), camera, noise, 2)),
            camera.width * camera.height);
}

TEST(FormDepthImage, HolesAtGrazingIncidence) {
  const CameraInfo camera = SmallCamera();
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy);
  DepthNoiseOptions noise;
  noise.dropout_probability = 0.0;
  noise.max_range_m = 1000.0;  // only the angle matters here
  for (double tilt_deg : {30.0, 60.0, 70.0, 80.0}) {
    SCOPED_TRACE(tilt_deg);
    const double tilt = tilt_deg * std::numbers::pi / 180.0;
    const Eigen::Vector3d normal(std::sin(tilt), 0.0, -std::cos(tilt));
    const RenderedView view = PlaneView(camera, 2.0, normal);
    const cv::Mat depth = FormDepthImage(view, camera, noise, 4);
    int holes = 0, expected_holes = 0;
    for (int y = 0; y < depth.rows; ++y)
      for (int x = 0; x < depth.cols; ++x) {
        if (view.depth_m.at<float>(y, x) <= 0.0f) continue;
        const Eigen::Vector3d ray = pinhole.Backproject(x, y, 1.0).normalized();
        const double incidence_deg = std::acos(std::abs(ray.dot(normal))) * 180.0 / std::numbers::pi;
        if (std::abs(incidence_deg - noise.max_incidence_deg) < 0.01) continue;  // float normals at the edge
        const bool hole = depth.at<std::uint16_t>(y, x) == 0;
        ASSERT_EQ(hole, incidence_deg > noise.max_incidence_deg) << x << "," << y << " at " << incidence_deg;
        holes += hole;
        expected_holes += incidence_deg > noise.max_incidence_deg;
      }
    // Both regimes are exercised: at 30 degrees no pixel is past 75, from 60 on the far side is.
    if (tilt_deg == 30.0) {
      EXPECT_EQ(expected_holes, 0);
    } else {
      EXPECT_GT(expected_holes, 0);
    }
    EXPECT_EQ(holes, expected_holes);
  }
}

TEST(FormDepthImage, DropoutFractionIsTheProbability) {
  const CameraInfo camera = SmallCamera();
  for (double p : {0.002, 0.05, 0.3}) {
    DepthNoiseOptions noise;
    noise.dropout_probability = p;
    const cv::Mat depth = FormDepthImage(PlaneView(camera, 1.0, {0, 0, -1}), camera, noise, 8);
    const double n = static_cast<double>(depth.total());
    const double holes = n - cv::countNonZero(depth);
    EXPECT_NEAR(holes, n * p, 4.0 * std::sqrt(n * p * (1.0 - p)) + 1.0) << p;
  }
}

TEST(FormDepthImage, DeterministicAndIndependentOfTheThreadCount) {
  const CameraInfo camera = SmallCamera();
  const DepthNoiseOptions noise;
  const RenderedView view = PlaneView(camera, 2.5, Eigen::Vector3d(0.5, 0.1, -1.0).normalized());
  const cv::Mat a = FormDepthImage(view, camera, noise, 5, 1);
  for (int threads : {2, 5}) EXPECT_EQ(cv::norm(a, FormDepthImage(view, camera, noise, 5, threads), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, FormDepthImage(view, camera, noise, 6, 1), cv::NORM_INF), 0.0);
}

TEST(FormDepthImage, RejectsAMismatchedRender) {
  CameraInfo camera = SmallCamera();
  const RenderedView view = PlaneView(camera, 1.0, {0, 0, -1});
  camera.width = 100;
  EXPECT_THAT(ErrorOf([&] { FormDepthImage(view, camera, {}, 1); }), HasSubstr("render is 160x120"));
}

// ------------------------------------------------------------------------------------------ seeds, options
TEST(ShotSeed, DependsOnEveryInputOnly) {
  const std::uint64_t base = ShotSeed(1, 0.5, 10.0, 0);
  EXPECT_EQ(base, ShotSeed(1, 0.5, 10.0, 0));
  EXPECT_NE(base, ShotSeed(2, 0.5, 10.0, 0));
  EXPECT_NE(base, ShotSeed(1, 0.5 + 1e-9, 10.0, 0));
  EXPECT_NE(base, ShotSeed(1, 0.5, 10.5, 0));
  EXPECT_NE(base, ShotSeed(1, 0.5, 10.0, 1));
  EXPECT_EQ(ShotSeed(1, 0.0, 10.0, 0), ShotSeed(1, -0.0, 10.0, 0));
}

TEST(VirtualCameraOptions, CheckNamesTheField) {
  const auto error_with = [](auto change) {
    VirtualCameraOptions options;
    change(options);
    return ErrorOf([&] { options.Check(); });
  };
  EXPECT_TRUE(VirtualCameraOptions{}.Check());
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.camera.fx = 0; }), HasSubstr("fx"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.limits.min_exposure_ms = 0; }), HasSubstr("min_exposure_ms"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.limits.max_gain = 0.5; }), HasSubstr("max_gain"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.noise.read_noise_electrons = -1; }),
              HasSubstr("read_noise_electrons"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.depth.max_range_m = 0.1; }), HasSubstr("max_range_m"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.depth.max_incidence_deg = 95; }),
              HasSubstr("max_incidence_deg"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.depth.dropout_probability = 1.0; }),
              HasSubstr("dropout_probability"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.motion_blur.subframe_ms = 0; }), HasSubstr("subframe_ms"));
  EXPECT_THAT(error_with([](VirtualCameraOptions& o) { o.motion_blur.max_subframes = 0; }),
              HasSubstr("max_subframes"));
}

}  // namespace
}  // namespace hdrslam
