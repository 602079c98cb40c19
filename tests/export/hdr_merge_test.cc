// The HDR merge (eq. 3) of a simulated exposure stack against the simulator's true irradiance, and the
// `hdrslam-export merge` command on the same stack written to disk.
#include "hdrslam/export/hdr_merge.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include <OpenImageIO/imageio.h>

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/response_models.h"
#include "hdrslam/sim/calibration_stack.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/pipeline.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

StackSimulationOptions SmallStack() {
  StackSimulationOptions options;
  options.width = 96;
  options.height = 72;
  options.seed = 3;
  return options;  // 24 exposures 0.25..320 ms, 2000 electrons at mid grey (2.2% shot noise per image)
}

double NearestRank(std::vector<double> values, double percentile) {
  const std::size_t rank = std::min(values.size() - 1, static_cast<std::size_t>(std::ceil(percentile / 100.0 * values.size())) - 1);
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(rank), values.end());
  return values[rank];
}

TEST(HdrMerge, AgreesWithTheTrueIrradiance) {
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  const SimulatedStack stack = SimulateExposureStack(model, SmallStack());
  const InverseResponse crf = model.ToInverseResponse();
  const HdrMergeResult merge = MergeExposureStack(stack.images, stack.exposures_ms, crf, VignettingMap());
  EXPECT_EQ(merge.images, 24);
  // The robust pass leaves out the tails of the noise only (measured 0.85% of the observations at 6 sigmas).
  EXPECT_LT(merge.outlier_fraction, 0.02);
  // The stack spans 0.002..5 irradiance x 0.25..320 ms: every pixel is well exposed in some image.
  EXPECT_EQ(merge.valid_fraction, 1.0);
  // U is normalised to 1 at level 254, so L = E x t / Inverse(254 / 255) / t: the map scale per channel.
  for (int c = 0; c < 3; ++c) {
    SCOPED_TRACE(ChannelName(c));
    const double scale = 1.0 / model.channels[c].Inverse(254.0 / 255.0);
    std::vector<double> errors;
    for (int y = 0; y < merge.radiance.rows; ++y)
      for (int x = 0; x < merge.radiance.cols; ++x) {
        const double truth = scale * stack.irradiance.at<cv::Vec3f>(y, x)[c];
        errors.push_back(std::abs(merge.radiance.at<cv::Vec3f>(y, x)[c] / truth - 1.0));
      }
    // Shot noise is 2.2% per image at mid grey and each pixel is valid in ~10 images, weighted by inverse
    // variance: ~1% expected, 8-bit quantisation adds less; the tails are the darkest and brightest pixels,
    // valid in fewer images.
    EXPECT_LT(NearestRank(errors, 50.0), 0.015);
    EXPECT_LT(NearestRank(errors, 99.0), 0.05);
  }
  // The weights are the Preprocessor's: positive wherever valid.
  double lo, hi;
  cv::minMaxLoc(merge.confidence, &lo, &hi);
  EXPECT_GT(lo, 0.0);
}

TEST(HdrMerge, NeverValidPixelsGetTheSaturationOfEq5) {
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  StackSimulationOptions options = SmallStack();
  options.num_exposures = 3;
  options.min_exposure_ms = 1000.0;  // everything overexposed in all three
  options.max_exposure_ms = 4000.0;
  options.min_irradiance = 1.0;
  const SimulatedStack stack = SimulateExposureStack(model, options);
  const HdrMergeResult merge =
      MergeExposureStack(stack.images, stack.exposures_ms, model.ToInverseResponse(), VignettingMap());
  EXPECT_EQ(merge.valid_fraction, 0.0);
  // Always overexposed: + the shortest exposure (1000 ms), to the log code's 0.034%.
  EXPECT_NEAR(merge.saturation.at<float>(10, 10), 1000.0f, 0.5f);
  EXPECT_EQ(merge.radiance.at<cv::Vec3f>(10, 10), cv::Vec3f(0, 0, 0));
}

// Relative error of the merged radiance against the truth, per pixel where `where` is set and the merge valid,
// the largest of the three channels.
std::vector<double> RadianceErrors(const HdrMergeResult& merge, const SimulatedStack& stack,
                                   const CameraResponseModel& model, const cv::Mat& where) {
  std::vector<double> errors;
  for (int y = 0; y < merge.radiance.rows; ++y)
    for (int x = 0; x < merge.radiance.cols; ++x) {
      if (!where.at<std::uint8_t>(y, x) || !merge.valid.at<std::uint8_t>(y, x)) continue;
      double worst = 0.0;
      for (int c = 0; c < 3; ++c) {
        const double truth = stack.irradiance.at<cv::Vec3f>(y, x)[c] / model.channels[c].Inverse(254.0 / 255.0);
        worst = std::max(worst, std::abs(merge.radiance.at<cv::Vec3f>(y, x)[c] / truth - 1.0));
      }
      errors.push_back(worst);
    }
  return errors;
}

bool AllFinite(const cv::Mat& image) { return cv::checkRange(image, true, nullptr, -1e30, 1e30); }

// Issue 21, item 7: a registered real stack's fill and a moving object. Blue fill (0, 0, 255) along the borders,
// wider in some images, and a patch covering 5% of the image that moves between exposures.
TEST(HdrMerge, IgnoresFillAndAMovingPatchAndWritesOnlyFiniteValues) {
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  StackSimulationOptions options = SmallStack();
  options.fill_border_px = 5;
  options.fill_jitter_px = 3;
  options.moving_patch_fraction = 0.05;
  for (const std::array<int, 3> fill : {std::array<int, 3>{0, 0, 255}, std::array<int, 3>{128, 128, 128}}) {
    SCOPED_TRACE(fmt::format("fill {} {} {}", fill[0], fill[1], fill[2]));
    options.fill_rgb = fill;
    const SimulatedStack stack = SimulateExposureStack(model, options);
    const InverseResponse crf = model.ToInverseResponse();
    const HdrMergeResult merge = MergeExposureStack(stack.images, stack.exposures_ms, crf, VignettingMap());
    HdrMergeOptions plain;
    plain.outlier_sigmas = 0.0;
    plain.constant_tolerance = -1;
    const HdrMergeResult unguarded = MergeExposureStack(stack.images, stack.exposures_ms, crf, VignettingMap(), plain);
    for (const cv::Mat& channel : {merge.radiance, merge.confidence, merge.saturation})
      EXPECT_TRUE(AllFinite(channel));
    // The static pixels: the clean stack's bounds (AgreesWithTheTrueIrradiance: ~1% from 2.2% shot noise over ~10
    // images; the tails are the darkest and brightest pixels).
    // (The patch, at a new place in each of the 24 images, visibly changes most pixels in some image: static are the
    // pixels out of the widest fill strip that it never visibly changed, about a fifth of the image.)
    const int border = options.fill_border_px + options.fill_jitter_px;
    cv::Mat static_pixels = cv::Mat::zeros(stack.moved.size(), CV_8UC1);
    static_pixels(cv::Rect(border, border, options.width - 2 * border, options.height - 2 * border)).setTo(255);
    static_pixels &= stack.moved == 0;
    const std::vector<double> errors = RadianceErrors(merge, stack, model, static_pixels);
    ASSERT_GT(errors.size(), static_cast<std::size_t>(0.15 * options.width * options.height));
    // The bound is the noise's: the same pixels of the same stack without fill and patch (the generators are
    // separate, so their observations are identical), merged the same way.
    const SimulatedStack clean = SimulateExposureStack(model, SmallStack());
    const std::vector<double> clean_errors =
        RadianceErrors(MergeExposureStack(clean.images, clean.exposures_ms, crf, VignettingMap()), clean, model,
                       static_pixels);
    EXPECT_LT(NearestRank(errors, 50.0), 1.05 * NearestRank(clean_errors, 50.0));
    EXPECT_LT(NearestRank(errors, 99.0), 1.1 * NearestRank(clean_errors, 99.0));
    // Where the patch passed, the robust pass keeps the scene (patch observations are 4x darker): within the
    // static pixels' p99 for 90% of them, where the plain mean is pulled off.
    const std::vector<double> moved = RadianceErrors(merge, stack, model, stack.moved);
    const std::vector<double> moved_plain = RadianceErrors(unguarded, stack, model, stack.moved);
    ASSERT_GT(moved.size(), 50u);
    EXPECT_LT(NearestRank(moved, 90.0), 0.05);
    EXPECT_GT(NearestRank(moved_plain, 90.0), 2.0 * NearestRank(moved, 90.0));
    // Fill: nothing of it is a radiance. The 5-pixel strips are fill in every image: constant across the stack
    // (grey fill is valid and would be a radiance otherwise), no valid value, and finite 0s.
    const cv::Rect inner(options.fill_border_px, options.fill_border_px, options.width - 2 * options.fill_border_px,
                         options.height - 2 * options.fill_border_px);
    const double strips = 1.0 - static_cast<double>(inner.area()) / (options.width * options.height);
    EXPECT_NEAR(merge.constant_fraction, strips, 0.01);
    EXPECT_EQ(merge.valid.at<std::uint8_t>(1, 1), 0);
    EXPECT_EQ(merge.radiance.at<cv::Vec3f>(1, 1), cv::Vec3f(0, 0, 0));
    // Measured (blue, grey fill): static p50 1.49%, p99 3.87%, 3.81% beside the clean stack's 1.51%, 3.96%; where
    // the patch passed p90 2.9%, 3.6% against the plain mean's 62%, 99%.
  }
}

TEST(HdrMergeTool, WritesTheExrAndRefusesToOverwrite) {
  testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  const SimulatedStack stack = SimulateExposureStack(model, SmallStack());
  const fs::path list = WriteSimulatedStack(stack, dir / "stack");
  WriteInverseResponse(dir / "crf.txt", model.ToInverseResponse(), {"test"});
  const fs::path out = dir / "merged.exr";
  const std::string args = "merge '" + list.string() + "' --crf '" + (dir / "crf.txt").string() + "' -o '" + out.string() + "'";
  auto run = testing::RunToolCommand("export", args);
  ASSERT_EQ(run.exit_code, 0) << run.output;
  auto input = OIIO::ImageInput::open(out.string());
  ASSERT_TRUE(input);
  const OIIO::ImageSpec& spec = input->spec();
  std::vector<std::string> names(spec.channelnames.begin(), spec.channelnames.end());
  EXPECT_THAT(names, ::testing::UnorderedElementsAre("R", "G", "B", "confidence", "saturation", "valid"));
  std::vector<float> pixels(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  const int g = static_cast<int>(std::find(names.begin(), names.end(), "G") - names.begin());
  const double truth = stack.irradiance.at<cv::Vec3f>(5, 7)[1] / model.channels[1].Inverse(254.0 / 255.0);
  EXPECT_NEAR(pixels[(5 * spec.width + 7) * spec.nchannels + g] / truth, 1.0, 0.05);
  input->close();

  run = testing::RunToolCommand("export", args);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr(out.string()));
  EXPECT_THAT(run.output, HasSubstr("--overwrite"));
  EXPECT_EQ(testing::RunToolCommand("export", args + " --overwrite").exit_code, 0);
}


HdrMergeResult ToExr(const fs::path& list, const fs::path& crf, const fs::path& output, bool overwrite) {
  HdrMergeFiles files;
  files.input.paths = {list};
  files.crf = crf;
  files.output = output;
  files.overwrite = overwrite;
  std::istringstream no_stdin;
  return MergeExposureStackToExr(files, no_stdin);
}

TEST(HdrMerge, ToExrChecksTheOutputBeforeReadingPixels) {
  testing::TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  const SimulatedStack stack = SimulateExposureStack(model, SmallStack());
  const fs::path list = WriteSimulatedStack(stack, dir / "stack");
  const fs::path crf = dir / "crf.txt";
  WriteInverseResponse(crf, model.ToInverseResponse(), {"test"});
  const fs::path image = ReadExposureStack(list).images.front().path;
  const std::string image_bytes = testing::ReadText(image);
  // One of the stack's images as the output: refused, with or without overwrite, and left as it was.
  for (const bool overwrite : {false, true}) {
    EXPECT_THAT(testing::ErrorOf([&] { ToExr(list, crf, image, overwrite); }),
                HasSubstr(image.string()));
    EXPECT_EQ(testing::ReadText(image), image_bytes);
  }
  const fs::path out = dir / "merged.exr";
  const HdrMergeResult result = ToExr(list, crf, out, false);
  EXPECT_EQ(result.radiance.size(), cv::Size(SmallStack().width, SmallStack().height));
  EXPECT_THAT(testing::ErrorOf([&] { ToExr(list, crf, out, false); }),
              HasSubstr("--overwrite"));
  EXPECT_NO_THROW(ToExr(list, crf, out, true));
}

// Section 1 of the export issue: the merge of a static exposure stack agrees with the model's radiance of the same
// scene. A static virtual camera in the office (its own CRF, vignetting, sensor noise) shoots a stack and, as a
// recorded sequence, frames cycling through three exposures that DenseSlam fuses; the model's predicted radiance at
// that pose is compared with the merge pixel by pixel.
TEST(HdrMerge, AgreesWithTheModelsRadianceOfTheSameScene) {
  SyntheticSourceOptions options;
  options.scene = "office";
  options.camera.camera = testing::ScaledCamera(160, 120);
  options.path.kind = PathKind::kStatic;
  options.path.duration_s = 2.0;
  options.camera.seed = 9;
  options.scene_options.cache_texel_m = 0.03;
  const std::unique_ptr<VirtualCamera> camera = MakeVirtualCamera(options);
  const CameraInfo& info = camera->options().camera;
  const InverseResponse crf = camera->response().ToInverseResponse();

  std::vector<cv::Mat> images;
  std::vector<double> exposures;
  for (const double t : {1.0, 2.0, 4.0, 8.0, 16.0, 32.0}) {
    const VirtualShot shot = camera->Capture(0.0, t);
    images.push_back(shot.rgb);
    exposures.push_back(shot.exposure_ms);
  }
  const HdrMergeResult merge = MergeExposureStack(images, exposures, crf, camera->vignetting());

  DenseSlam slam(info, crf, camera->vignetting(), SlamOptions{});
  const double cycle[] = {2.0, 8.0, 32.0};
  for (int i = 0; i < 12; ++i) {
    const VirtualShot shot = camera->Capture(i / 30.0, cycle[i % 3]);
    ASSERT_TRUE(slam.ProcessFrame(RgbdInputFromShot(shot, i, info)).fused) << "frame " << i;
  }
  // The prediction follows the last fusion at the (static) tracked pose.
  const cv::Mat& model = slam.prediction().radiance;
  ASSERT_EQ(model.size(), merge.radiance.size());
  std::vector<double> errors, ratios[3];
  for (int y = 0; y < model.rows; ++y)
    for (int x = 0; x < model.cols; ++x) {
      const cv::Vec3f m = model.at<cv::Vec3f>(y, x), h = merge.radiance.at<cv::Vec3f>(y, x);
      if (!(m[0] > 0 && m[1] > 0 && m[2] > 0 && h[0] > 0 && h[1] > 0 && h[2] > 0)) continue;
      for (int c = 0; c < 3; ++c) {
        errors.push_back(std::abs(m[c] / h[c] - 1.0));
        ratios[c].push_back(m[c] / h[c]);
      }
    }
  // The same map scale (eq. 2 on both sides): no channel is off by a factor.
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(NearestRank(ratios[c], 50.0), 1.0, 0.01) << ChannelName(c);
  ASSERT_GT(errors.size(), 3u * model.total() / 2);  // most of the view has valid colour in both
  // Each side averages several noisy observations (~1% each, see above); splatted surfels sample the image a
  // fraction of a pixel off, which matters only at texture edges, so the median is tight and the tail is not.
  EXPECT_LT(NearestRank(errors, 50.0), 0.03);  // 2.5% measured
  EXPECT_LT(NearestRank(errors, 90.0), 0.15);  // 7.5% measured
}

}  // namespace
}  // namespace hdrslam
