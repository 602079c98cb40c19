// Preprocessing on frames of the simulated office: vertex and normal maps reproduce the rendered geometry,
// undistortion maps a distorted raw frame onto the pinhole render, radiance is exposure-normalised with its
// confidence following the noise model, and mismatched inputs are refused.
#include "hdrslam/slam/frame.h"

#include <cmath>

#include <gtest/gtest.h>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/simulated_outputs.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/hdr_colour.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

CameraInfo SmallCamera() { return testing::ScaledCamera(320, 240); }

struct SimulatedInput {
  RenderedView truth;
  RgbdInput input;
};

// The synthetic source's camera on its built-in hand-held path through the office (noise-free sensor, so
// differences below are the preprocessing's own).
SimulatedInput Simulate(const CameraInfo& camera, double exposure_ms, bool depth_noise) {
  SyntheticSourceOptions options;
  options.scene = "office";
  options.camera.camera = camera;
  options.camera.noise.enabled = false;
  options.camera.depth.enabled = depth_noise;
  options.response = "gamma-knee";
  options.vignetting = "none";
  options.path.duration_s = 1.0;
  options.scene_options.cache_texel_m = 0.02;
  const auto virtual_camera = MakeVirtualCamera(options);
  const VirtualShot shot = virtual_camera->Capture(0.5, exposure_ms);
  SimulatedInput sim;
  sim.truth = shot.truth;
  sim.input.rgb = shot.rgb;
  sim.input.depth = shot.depth;
  sim.input.depth_scale = camera.depth_scale;
  sim.input.exposure_ms = shot.exposure_ms;
  return sim;
}

InverseResponse TrueCrf() { return SensorResponse::FromModel(BuiltinResponseModel("gamma-knee")).ToInverseResponse(); }

TEST(Preprocessor, VertexAndNormalMapsReproduceTheRenderedGeometry) {
  const CameraInfo camera = SmallCamera();
  const SimulatedInput sim = Simulate(camera, 8.0, /*depth_noise=*/false);
  const Preprocessor preprocessor(camera, TrueCrf(), VignettingMap());
  const Frame frame = preprocessor.Process(sim.input);

  ASSERT_EQ(frame.levels[1].depth.cols, 160);
  ASSERT_EQ(frame.levels[2].depth.rows, 60);
  EXPECT_FLOAT_EQ(frame.levels[1].intrinsics.fx, 131.25f);
  EXPECT_FLOAT_EQ(frame.levels[1].intrinsics.cx, 79.5f);
  int checked = 0, normals_checked = 0, normals_close = 0;
  for (int y = 2; y < camera.height - 2; ++y)
    for (int x = 2; x < camera.width - 2; ++x) {
      const float z_true = sim.truth.depth_m.at<float>(y, x);
      const cv::Vec3f v = frame.levels[0].vertex.at<cv::Vec3f>(y, x);
      if (z_true <= 0.4f || v[2] <= 0.0f) continue;
      // Depth quantisation (1/5000 m) and the bilateral filter across a curved or slanted surface: a few mm.
      ASSERT_NEAR(v[2], z_true, 0.01f * z_true) << x << "," << y;
      EXPECT_NEAR(v[0], (x - camera.cx) / camera.fx * v[2], 1e-5);
      ++checked;
      const cv::Vec3f n = frame.levels[0].normal.at<cv::Vec3f>(y, x);
      const cv::Vec3f n_true = sim.truth.normal.at<cv::Vec3f>(y, x);
      if (n.dot(n) == 0.0f) continue;
      ++normals_checked;
      if (n.dot(n_true) > std::cos(10.0 * M_PI / 180.0)) ++normals_close;
    }
  EXPECT_GT(checked, camera.width * camera.height / 2);
  // Normals from differences of quantised depth: most within 10 degrees, the rest at edges and corners.
  EXPECT_GT(normals_close, 0.85 * normals_checked);
}

TEST(Preprocessor, UndistortionMapsTheRawFrameOntoThePinholeImage) {
  CameraInfo pinhole = SmallCamera();
  CameraInfo distorted = pinhole;
  distorted.distortion = std::array<double, 5>{0.12, -0.2, 0.001, -0.001, 0.05};
  const SimulatedInput raw = Simulate(distorted, 8.0, false);
  const SimulatedInput ideal = Simulate(pinhole, 8.0, false);
  const Frame frame = Preprocessor(distorted, TrueCrf(), VignettingMap()).Process(raw.input);
  const Frame reference = Preprocessor(pinhole, TrueCrf(), VignettingMap()).Process(ideal.input);
  // Nearest-neighbour resampling: the undistorted frame shows what the pinhole camera sees at the same pixel
  // (textured surfaces: levels agree within rounding), except where a one-pixel shift crosses an edge.
  auto agreement = [&](const Frame& f) {
    int agree = 0, compared = 0;
    for (int y = 10; y < pinhole.height - 10; ++y)
      for (int x = 10; x < pinhole.width - 10; ++x) {
        const cv::Vec3b a = f.rgb.at<cv::Vec3b>(y, x), b = reference.rgb.at<cv::Vec3b>(y, x);
        // Only where the pinhole image has an edge (a shift shows there) and the raw image covers the pixel.
        const int gradient = std::abs(reference.rgb.at<cv::Vec3b>(y, x + 1)[1] - reference.rgb.at<cv::Vec3b>(y, x - 1)[1]) +
                             std::abs(reference.rgb.at<cv::Vec3b>(y + 1, x)[1] - reference.rgb.at<cv::Vec3b>(y - 1, x)[1]);
        if (gradient < 30 || frame.levels[0].depth.at<float>(y, x) <= 0) continue;
        // Outside the centre, where the distortion shifts pixels by more than one.
        if (std::hypot(x - pinhole.cx, y - pinhole.cy) < 0.5 * std::hypot(pinhole.cx, pinhole.cy)) continue;
        ++compared;
        if (std::abs(a[1] - b[1]) <= 6) ++agree;
      }
    return static_cast<double>(agree) / compared;
  };
  const double undistorted = agreement(frame);
  EXPECT_GT(undistorted, 0.7);  // nearest neighbour: up to half a pixel off on edges
  // Without undistortion the same comparison fails far from the centre (the distortion is several pixels).
  const Frame not_undistorted = Preprocessor(pinhole, TrueCrf(), VignettingMap()).Process(raw.input);
  EXPECT_LT(agreement(not_undistorted), undistorted - 0.15);
  int depth_agree = 0, depth_compared = 0;
  for (int y = 10; y < pinhole.height - 10; ++y)
    for (int x = 10; x < pinhole.width - 10; ++x) {
      const float a = frame.levels[0].depth.at<float>(y, x), b = reference.levels[0].depth.at<float>(y, x);
      if (a <= 0 || b <= 0) continue;
      ++depth_compared;
      if (std::abs(a - b) < 0.02f * b) ++depth_agree;
    }
  EXPECT_GT(depth_agree, 0.95 * depth_compared);
}

TEST(Preprocessor, RadianceIsExposureNormalisedAndConfidenceGrowsWithExposure) {
  const CameraInfo camera = SmallCamera();
  const SimulatedInput short_shot = Simulate(camera, 4.0, false);
  const SimulatedInput long_shot = Simulate(camera, 16.0, false);
  const Preprocessor preprocessor(camera, TrueCrf(), VignettingMap());
  const Frame a = preprocessor.Process(short_shot.input);
  const Frame b = preprocessor.Process(long_shot.input);
  int both_valid = 0, valid_in_one_only = 0;
  double higher_confidence = 0;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const auto sa = static_cast<ColourState>(a.state.at<std::uint8_t>(y, x));
      const auto sb = static_cast<ColourState>(b.state.at<std::uint8_t>(y, x));
      if ((sa == ColourState::kUnder && sb == ColourState::kValid) ||
          (sa == ColourState::kValid && sb == ColourState::kOver))
        ++valid_in_one_only;
      if (sa != ColourState::kValid || sb != ColourState::kValid) {
        EXPECT_TRUE(std::isnan(sa == ColourState::kValid ? b.levels[0].intensity.at<float>(y, x)
                                                         : a.levels[0].intensity.at<float>(y, x)));
        continue;
      }
      const cv::Vec3f la = a.radiance.at<cv::Vec3f>(y, x), lb = b.radiance.at<cv::Vec3f>(y, x);
      // Levels in [40, 200] on the short side: rounding to a level changes U by at most 2.2 x 0.5 / 40 = 2.75% on
      // this gamma-2.2-like curve (less on the brighter long side); darker pixels are rounded coarser, and the knee
      // is steeper, so only the intensity (log luminance) is compared there.
      const float ia = a.levels[0].intensity.at<float>(y, x), ib = b.levels[0].intensity.at<float>(y, x);
      const cv::Vec3b level = short_shot.input.rgb.at<cv::Vec3b>(y, x);
      if (level[1] >= 40 && level[1] <= 200) {
        EXPECT_NEAR(la[1] / lb[1], 1.0, 0.05) << x << "," << y;
      }
      EXPECT_NEAR(ia, ib, 0.5f);
      if (b.colour_weight.at<float>(y, x) > a.colour_weight.at<float>(y, x)) ++higher_confidence;
      ++both_valid;
    }
  EXPECT_GT(both_valid, 1000);
  EXPECT_GT(valid_in_one_only, 100);  // the office spans more than one exposure
  // The same radiance seen 4x longer has a 4x larger signal: its inverse variance is higher almost everywhere.
  EXPECT_GT(higher_confidence, 0.9 * both_valid);
}

// Two fronto-parallel planes (1 m left of column 160, 2 m right of it), a hole and one flying pixel: every
// pixel beside the step, the hole or the image border keeps its normal (one-sided differences), and the
// flying pixel, continuous on no side, gets none.
TEST(Preprocessor, NormalsReachDepthEdgesHolesAndBordersButNotFlyingPixels) {
  const CameraInfo camera = SmallCamera();
  RgbdInput input;
  input.rgb = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(100, 100, 100));
  input.depth = cv::Mat(camera.height, camera.width, CV_16U);
  input.depth_scale = camera.depth_scale;
  input.exposure_ms = 10.0;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x)
      input.depth.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>((x < 160 ? 1.0 : 2.0) * camera.depth_scale);
  input.depth(cv::Rect(60, 100, 20, 20)).setTo(0);                                   // a hole
  input.depth.at<std::uint16_t>(50, 240) = static_cast<std::uint16_t>(1.5 * camera.depth_scale);  // flying
  const Frame frame = Preprocessor(camera, TrueCrf(), VignettingMap()).Process(input);
  const cv::Mat& normal = frame.levels[0].normal;
  const cv::Mat& vertex = frame.levels[0].vertex;
  int with_normal = 0;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const cv::Vec3f n = normal.at<cv::Vec3f>(y, x);
      if (vertex.at<cv::Vec3f>(y, x)[2] <= 0.0f || (y == 50 && x == 240)) {
        EXPECT_EQ(n.dot(n), 0.0f) << x << "," << y;
        continue;
      }
      // A plane facing the camera: the normal is -z exactly (differences of equal depths).
      ASSERT_NEAR(n[2], -1.0f, 1e-5f) << x << "," << y;
      ++with_normal;
    }
  EXPECT_EQ(with_normal, camera.width * camera.height - 20 * 20 - 1);
}

TEST(Preprocessor, PyramidKeepsDepthEdgesAndSaturationMarks) {
  const CameraInfo camera = SmallCamera();
  const SimulatedInput sim = Simulate(camera, 60.0, false);  // long: the window and lamp saturate
  const Frame frame = Preprocessor(camera, TrueCrf(), VignettingMap()).Process(sim.input);
  int saturated_blocks = 0;
  for (int l = 1; l < kPyramidLevels; ++l) {
    const FrameLevel& fine = frame.levels[l - 1];
    const FrameLevel& coarse = frame.levels[l];
    for (int y = 0; y < coarse.depth.rows; ++y)
      for (int x = 0; x < coarse.depth.cols; ++x) {
        const float d = coarse.depth.at<float>(y, x);
        float lo = 1e9f, hi = 0;
        bool all_nan = true;
        for (int k = 0; k < 4; ++k) {
          const float f = fine.depth.at<float>(2 * y + k / 2, 2 * x + k % 2);
          if (f > 0) lo = std::min(lo, f), hi = std::max(hi, f);
          all_nan = all_nan && std::isnan(fine.intensity.at<float>(2 * y + k / 2, 2 * x + k % 2));
        }
        // A coarse depth is a mean of agreeing fine depths: never outside the block's range (no phantom).
        if (d > 0) {
          ASSERT_GE(d, lo - 1e-5f);
          ASSERT_LE(d, hi + 1e-5f);
        }
        EXPECT_EQ(std::isnan(coarse.intensity.at<float>(y, x)), all_nan);
        if (all_nan) ++saturated_blocks;
      }
  }
  EXPECT_GT(saturated_blocks, 0);
}

TEST(Preprocessor, RefusesMismatchedInputs) {
  const CameraInfo camera = SmallCamera();
  const Preprocessor preprocessor(camera, InverseResponse::Srgb(), VignettingMap());
  RgbdInput input;
  input.index = 7;
  input.rgb = cv::Mat(240, 320, CV_8UC3, cv::Scalar::all(100));
  input.depth = cv::Mat(120, 160, CV_16U, cv::Scalar(5000));
  input.exposure_ms = 5.0;
  try {
    preprocessor.Process(input);
    FAIL() << "size mismatch accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 7"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("160x120"), std::string::npos) << e.what();
  }
  input.depth = cv::Mat(240, 320, CV_16U, cv::Scalar(5000));
  input.exposure_ms = -1.0;
  EXPECT_THROW(preprocessor.Process(input), Error);
  input.exposure_ms.reset();  // unknown exposure: radiance up to a scale, exposure 1
  const Frame frame = preprocessor.Process(input);
  EXPECT_FALSE(frame.exposure_known);
  EXPECT_EQ(frame.exposure_ms, 1.0);
  EXPECT_THROW(Preprocessor(camera, InverseResponse::Srgb(), VignettingMap::Uniform(64, 48)), Error);
}

}  // namespace
}  // namespace hdrslam
