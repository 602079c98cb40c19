#include "hdrslam/radiometry/vignetting_calibration.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/sim/flat_field.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/heatmap.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::TempDir;

const CameraResponseModel& Model() {
  static const CameraResponseModel model = BuiltinResponseModel("gamma-knee");
  return model;
}

std::vector<FlatFieldFrame> ToFrames(const SimulatedFlatField& data) {
  std::vector<FlatFieldFrame> frames;
  for (std::size_t k = 0; k < data.images.size(); ++k)
    frames.push_back({data.images[k], data.exposures_ms[k], "frame " + std::to_string(k)});
  return frames;
}

// Expected per-pixel RMS relative error from the injected noise: shot + read noise at the map's mean level
// and 8-bit quantisation (the CRF's relative step there, / sqrt(12)), averaged over the frames; plus the gauge
// tilt the fit cannot see: the true frames' mean gradient, as the RMS of that tilt over the image.
double NoiseTolerance(const FlatFieldSimulationOptions& options, const SimulatedFlatField& data,
                      const CameraResponseModel& model) {
  const double mean_v = cv::mean(data.vignetting)[1];
  const double electrons = options.peak_electrons * mean_v;
  const double shot = std::sqrt(electrons + options.read_noise_electrons * options.read_noise_electrons) / electrons;
  const InverseResponse crf = model.ToInverseResponse();
  const double peak_x = model.channels[1].Inverse(options.peak_level / 255.0);
  const int level = std::clamp(static_cast<int>(std::lround(255.0 * model.channels[1].Forward(mean_v * peak_x))), 2, 252);
  const double quantisation = (crf(1, level + 1) - crf(1, level - 1)) / (2.0 * crf(1, level)) / std::sqrt(12.0);
  const double per_pixel = std::hypot(shot, quantisation) / std::sqrt(static_cast<double>(options.num_frames));
  cv::Vec2d mean_gradient(0, 0);
  for (const auto& g : data.gradients) mean_gradient += g / static_cast<double>(data.gradients.size());
  const double gauge = cv::norm(mean_gradient) / std::sqrt(12.0);
  return 2.0 * std::hypot(per_pixel, gauge);
}

TEST(FlatFieldCalibration, RecoversKnownMapUnderMovingGradient) {
  FlatFieldSimulationOptions sim;  // 160x120, 24 frames, 10-20% gradient, shadows
  const SimulatedFlatField data = SimulateFlatField(Model(), sim);
  const auto result = CalibrateVignettingFlatField(ToFrames(data), Model().ToInverseResponse());
  ASSERT_TRUE(result.ok) << result.message;
  const double tolerance = NoiseTolerance(sim, data, Model());
  EXPECT_LT(tolerance, 0.02);  // the test is meaningful
  const auto error = RmsRelativeError(result.map, data.vignetting);
  for (int c = 0; c < 3; ++c) EXPECT_LT(error[c], tolerance) << ChannelName(c) << " " << result.BriefReport();
  EXPECT_NO_THROW(VignettingMap{result.map});
  EXPECT_EQ(result.channels[1].unobserved_pixels, 0);
}

TEST(FlatFieldCalibration, GaugeFixesGainMeanAndGradientMean) {
  FlatFieldSimulationOptions sim;
  sim.shadow_probability = 0.0;
  sim.num_frames = 16;
  const SimulatedFlatField data = SimulateFlatField(Model(), sim);
  const auto result = CalibrateVignettingFlatField(ToFrames(data), Model().ToInverseResponse());
  ASSERT_TRUE(result.ok) << result.message;
  ASSERT_EQ(result.frames.size(), data.gradients.size());
  cv::Vec2d true_mean(0, 0), fitted_mean(0, 0);
  double log_gain = 0.0;
  for (std::size_t k = 0; k < data.gradients.size(); ++k) {
    true_mean += data.gradients[k] / 16.0;
    fitted_mean += cv::Vec2d(result.frames[k].gradient_x[1], result.frames[k].gradient_y[1]) / 16.0;
    log_gain += std::log(result.frames[k].gain[1]) / 16.0;
  }
  EXPECT_NEAR(fitted_mean[0], 0.0, 1e-3);
  EXPECT_NEAR(fitted_mean[1], 0.0, 1e-3);
  EXPECT_NEAR(log_gain, 0.0, 1e-3);
  // Each fitted gradient is the true one up to the (unobservable) common mean.
  for (std::size_t k = 0; k < data.gradients.size(); ++k) {
    EXPECT_NEAR(result.frames[k].gradient_x[1], data.gradients[k][0] - true_mean[0], 0.01) << k;
    EXPECT_NEAR(result.frames[k].gradient_y[1], data.gradients[k][1] - true_mean[1], 0.01) << k;
  }
  EXPECT_GT(result.channels[1].gradient_isotropy, 0.5);
  EXPECT_NE(result.gauge.find("mean zero"), std::string::npos);
  // Without gradient terms the same data gives a worse map.
  FlatFieldCalibrationOptions no_gradient;
  no_gradient.fit_gradient = false;
  const auto flat = CalibrateVignettingFlatField(ToFrames(data), Model().ToInverseResponse(), no_gradient);
  ASSERT_TRUE(flat.ok);
  EXPECT_GT(RmsRelativeError(flat.map, data.vignetting)[1], RmsRelativeError(result.map, data.vignetting)[1]);
}

TEST(FlatFieldCalibration, ExcludesSaturatedPixels) {
  // sRGB clips: the brighter frames saturate the centre, so each pixel sees a different subset of frames and
  // the lighting gradients no longer average out; the naive per-pixel mean is biased there, ours is not.
  const CameraResponseModel srgb = BuiltinResponseModel("srgb");
  FlatFieldSimulationOptions sim;
  sim.peak_level = 245.0;
  const SimulatedFlatField data = SimulateFlatField(srgb, sim);
  const auto result = CalibrateVignettingFlatField(ToFrames(data), srgb.ToInverseResponse());
  ASSERT_TRUE(result.ok) << result.message;
  int saturated = 0;
  for (const auto& f : result.frames) saturated += f.saturated_values;
  EXPECT_GT(saturated, 1000);
  const auto error = RmsRelativeError(result.map, data.vignetting);
  const double tolerance = NoiseTolerance(sim, data, srgb);
  for (int c = 0; c < 3; ++c) EXPECT_LT(error[c], tolerance) << ChannelName(c);
  const auto naive = RmsRelativeError(NaiveFlatFieldMap(ToFrames(data), srgb.ToInverseResponse()), data.vignetting);
  EXPECT_GT(naive[1], 1.5 * error[1]) << "naive " << naive[1] << " ours " << error[1];
}

TEST(FlatFieldCalibration, RejectsInconsistentFrames) {
  FlatFieldSimulationOptions sim;
  sim.num_frames = 4;
  auto frames = ToFrames(SimulateFlatField(Model(), sim));
  const InverseResponse crf = Model().ToInverseResponse();
  auto expect_error = [&](std::vector<FlatFieldFrame> input, const std::string& needle) {
    try {
      CalibrateVignettingFlatField(input, crf);
      FAIL() << "expected an error mentioning " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  auto bad = frames;
  bad[2].rgb = bad[2].rgb(cv::Rect(0, 0, 100, 100)).clone();
  expect_error(bad, "frame 2: image size 100x100 differs");
  bad = frames;
  bad[1].exposure_ms = 0.0;
  expect_error(bad, "frame 1: exposure 0 ms");
  expect_error({frames[0], frames[1]}, "at least 3");
  FlatFieldCalibrationOptions options;
  options.cell_size_px = 0;
  try {
    options.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cell_size_px"), std::string::npos);
  }
}

TEST(FlatFieldCalibration, LoadValidatesFilesBeforeReading) {
  TempDir dir;
  FlatFieldSimulationOptions sim;
  sim.num_frames = 3;
  const auto data = SimulateFlatField(Model(), sim);
  const auto list = WriteSimulatedFlatField(data, Model(), dir.path());
  EXPECT_EQ(LoadFlatFieldFrames(list).size(), 3u);
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { LoadFlatFieldFrames(dir / "missing.txt"); }).find("missing.txt"), std::string::npos);
  WriteImage(dir / "small.png", cv::Mat(50, 60, CV_8UC3, cv::Scalar(100, 100, 100)));
  testing::WriteText(dir / "sizes.txt", "flat_00.png 10\nsmall.png 10\n");
  const std::string sizes = message([&] { LoadFlatFieldFrames(dir / "sizes.txt"); });
  EXPECT_NE(sizes.find("sizes.txt:2"), std::string::npos) << sizes;
  EXPECT_NE(sizes.find("60x50"), std::string::npos) << sizes;
  testing::WriteText(dir / "gone.txt", "flat_00.png 10\nnot_there.png 10\n");
  EXPECT_NE(message([&] { LoadFlatFieldFrames(dir / "gone.txt"); }).find("not_there.png"), std::string::npos);
}

TEST(RadialModel, FitsAnExactRadialMap) {
  cv::Mat plane(60, 80, CV_32F);
  RadialModel truth{0.98, 43.0, 27.0, -0.3, -0.05, 0.01, 0.0};
  truth.Render(80, 60).copyTo(plane);
  const RadialModel fit = FitRadialModel(plane, {});
  EXPECT_LT(fit.rms_difference, 1e-4);
  EXPECT_NEAR(fit.cx, 43.0, 0.1);
  EXPECT_NEAR(fit.k1, -0.3, 0.01);
}

TEST(Heatmap, RendersPanelsWithColourBar) {
  cv::Mat a(40, 50, CV_32F, cv::Scalar(0.5f)), b(40, 50, CV_32F, cv::Scalar(1.0f));
  const cv::Mat image = RenderHeatmap({a, b}, {"R", "G"});
  EXPECT_EQ(image.type(), CV_8UC3);
  EXPECT_GT(image.cols, 100);
  TempDir dir;
  WriteImage(dir / "map.png", image);
  EXPECT_EQ(ReadRgb8(dir / "map.png").size(), image.size());
  EXPECT_THROW(RenderHeatmap({a}, {"R", "G"}), Error);
}

// ------------------------------------------------------------------------------------------- scene mode
// A textured plane Z = 2 m rendered analytically (ray-plane intersection) through the true map, seen from
// a grid of camera positions and roll angles, with 16-bit depth quantisation and shot noise.
struct PlaneScene {
  CameraInfo camera;
  std::vector<SceneFrame> frames;
  cv::Mat vignetting;
};

double Albedo(const Eigen::Vector3d& p) {
  return 0.45 + 0.2 * std::sin(2 * std::numbers::pi * p.x() / 0.9) * std::cos(2 * std::numbers::pi * p.y() / 0.7) +
         0.1 * std::sin(2 * std::numbers::pi * (p.x() + p.y()) / 1.3);
}

PlaneScene RenderPlaneScene() {
  PlaneScene scene;
  CameraInfo& cam = scene.camera;
  cam.width = 160, cam.height = 120, cam.fx = cam.fy = 140.0, cam.cx = 79.5, cam.cy = 59.5;
  scene.vignetting = MakeVignettingMap(cam.width, cam.height, VignettingShape{});
  const CameraResponseModel& model = Model();
  const double peak_x = model.channels[1].Inverse(200.0 / 255.0) / 0.7;  // albedo ~0.7 reaches level 200
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double electrons_per_x = 8000.0 / peak_x;
  int index = 0;
  for (double ty : {-0.35, 0.0, 0.35})
    for (double tx : {-0.45, 0.0, 0.45}) {
      const double roll = 0.15 * ((index % 3) - 1);
      SceneFrame frame;
      frame.world_from_camera = Eigen::Translation3d(tx, ty, 0.0) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ());
      frame.exposure_ms = 10.0 + 2.0 * (index % 2);
      frame.rgb = cv::Mat(cam.height, cam.width, CV_8UC3);
      frame.depth_m = cv::Mat(cam.height, cam.width, CV_32F);
      const Eigen::Matrix3d rotation = frame.world_from_camera.rotation();
      const Eigen::Vector3d origin = frame.world_from_camera.translation();
      for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
          const Eigen::Vector3d ray_camera((x - cam.cx) / cam.fx, (y - cam.cy) / cam.fy, 1.0);
          const Eigen::Vector3d ray = rotation * ray_camera;
          const double s = (2.0 - origin.z()) / ray.z();  // camera-frame depth, as ray_camera.z() = 1
          const Eigen::Vector3d hit = origin + s * ray;
          frame.depth_m.at<float>(y, x) = static_cast<float>(std::round(s * 5000.0) / 5000.0);
          for (int c = 0; c < 3; ++c) {
            const double albedo = Albedo(hit) * (1.0 + 0.05 * (c - 1));
            const double x_true = frame.exposure_ms / 10.0 * albedo * scene.vignetting.at<cv::Vec3f>(y, x)[c] * peak_x;
            const double e = x_true * electrons_per_x;
            const double noisy = std::max(0.0, e + normal(rng) * std::sqrt(e)) / electrons_per_x;
            frame.rgb.at<cv::Vec3b>(y, x)[c] =
                static_cast<std::uint8_t>(std::clamp(std::lround(255.0 * model.channels[c].Forward(noisy)), 0L, 255L));
          }
        }
      frame.source = "plane " + std::to_string(index++);
      scene.frames.push_back(std::move(frame));
    }
  return scene;
}

TEST(SceneCalibration, RecoversMapFromTexturedPlane) {
  const PlaneScene scene = RenderPlaneScene();
  SceneCalibrationOptions options;
  const auto result = CalibrateVignettingFromScene(scene.frames, scene.camera, Model().ToInverseResponse(), options);
  ASSERT_TRUE(result.ok) << result.message;
  EXPECT_GT(result.num_cells_or_points, 500);
  const auto error = RmsRelativeError(result.map, scene.vignetting);
  // Noise per observation ~1.2% (8000 electrons at the top, quantisation), ~10 observations per point and
  // thousands of points per node: the map is limited by the smoothness prior and bilinear interpolation.
  for (int c = 0; c < 3; ++c) EXPECT_LT(error[c], 0.015) << ChannelName(c) << " " << result.BriefReport();
  // Uncorrected, the map is off by the whole falloff: the fit did something.
  const auto uniform = RmsRelativeError(VignettingMap::Uniform(160, 120).factors(), scene.vignetting);
  EXPECT_GT(uniform[1], 5 * error[1]);
}

TEST(SceneCalibration, FailsCleanlyWithoutCameraMotion) {
  PlaneScene scene = RenderPlaneScene();
  std::vector<SceneFrame> still = {scene.frames[4], scene.frames[4]};
  const auto result = CalibrateVignettingFromScene(still, scene.camera, Model().ToInverseResponse());
  EXPECT_FALSE(result.ok);
  EXPECT_NE(result.message.find("different image positions"), std::string::npos) << result.message;
  scene.frames[3].depth_m = cv::Mat(10, 10, CV_32F);
  EXPECT_THROW(CalibrateVignettingFromScene(scene.frames, scene.camera, Model().ToInverseResponse()), Error);
}

}  // namespace
}  // namespace hdrslam
