// hdrslam-evaluate end to end on data the tests make: a trajectory moved by a known rigid transform with known
// noise (ATE and RPE are that noise), CRFs and vignetting maps against perturbed copies, an exposure stack
// rendered through a known response (consistent with the true CRF, off by a known ratio with a distorted one),
// and a simulated recording reconstructed by hdrslam-reconstruct (the numbers of the library's metrics). Bad
// input: missing files, malformed lines, no association, a bad --delta; nothing written then.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/eval/model_evaluation.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/radiometry/response_models.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(ReadText(path)); }

// A helix of 3 turns in 20 s at 30 Hz, the camera looking at its axis (metres, seconds).
std::vector<StampedPose> Helix(int n) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < n; ++i) {
    const double t = i / 30.0, angle = 2.0 * M_PI * 3.0 * t / 20.0;
    StampedPose p;
    p.timestamp = 1000.0 + t;
    p.world_from_camera.translation() = Eigen::Vector3d(2.0 * std::cos(angle), 2.0 * std::sin(angle), 0.05 * t);
    p.world_from_camera.linear() = Eigen::AngleAxisd(angle + M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    poses.push_back(p);
  }
  return poses;
}

// The truth in another world frame, with isotropic position noise of sigma per axis and stamps 4 ms late.
std::vector<StampedPose> NoisyMovedCopy(const std::vector<StampedPose>& truth, double sigma_m, unsigned seed) {
  Eigen::Isometry3d other_from_world = Eigen::Isometry3d::Identity();
  other_from_world.linear() = Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  other_from_world.translation() = Eigen::Vector3d(-3.0, 1.0, 0.4);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_m);
  std::vector<StampedPose> estimate = truth;
  for (StampedPose& p : estimate) {
    p.timestamp += 0.004;
    p.world_from_camera = other_from_world * p.world_from_camera;
    p.world_from_camera.translation() += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  return estimate;
}

class EvaluateTrajectory : public ::testing::Test {
 protected:
  void SetUp() override {
    truth_ = Helix(kPoses);
    WriteTumTrajectory(dir_ / "groundtruth.txt", truth_);
    WriteTumTrajectory(dir_ / "estimate.txt", NoisyMovedCopy(truth_, kSigma, 17));
  }
  static constexpr int kPoses = 600;
  static constexpr double kSigma = 0.003;
  TempDir dir_;
  std::vector<StampedPose> truth_;
};

TEST_F(EvaluateTrajectory, AteOfANoisyRigidlyMovedCopyIsTheNoise) {
  const auto run = RunToolCommand("evaluate", "ate " + Quote(dir_ / "groundtruth.txt") + " " +
                                                  Quote(dir_ / "estimate.txt") + " --json " + Quote(dir_ / "ate.json") +
                                                  " --plot " + Quote(dir_ / "plots"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("ATE [m]"));
  const nlohmann::json json = ReadJson(dir_ / "ate.json");
  EXPECT_EQ(json["associated"], kPoses);
  // |noise| over 3 axes: RMSE sigma sqrt(3); the sample RMSE of n poses has a relative std of sqrt(6 / n) / 6
  // (1.7% at 600), and the alignment absorbs 6 of the 3n degrees of freedom. Tolerance: 4 std.
  const double expected = kSigma * std::sqrt(3.0);
  EXPECT_NEAR(json["ate_m"]["rmse"].get<double>(), expected, 4.0 * expected * std::sqrt(6.0 / kPoses) / 6.0);
  // Mean of a chi(3) sigma: 2 sqrt(2 / pi) sigma.
  EXPECT_NEAR(json["ate_m"]["mean"].get<double>(), 2.0 * std::sqrt(2.0 / M_PI) * kSigma, 0.1 * kSigma);
  for (const char* plot : {"ate_trajectory.png", "ate_histogram.png"}) {
    const cv::Mat image = ReadImage(dir_ / "plots" / plot);
    EXPECT_EQ(image.cols, 640) << plot;
  }
}

TEST_F(EvaluateTrajectory, RpePerFrameAndPerSecondIsTheNoiseOfTwoPoses) {
  const auto run = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " +
                                                  Quote(dir_ / "estimate.txt") + " --json " + Quote(dir_ / "rpe.json"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("1f"));
  EXPECT_THAT(run.output, HasSubstr("1s"));
  const nlohmann::json json = ReadJson(dir_ / "rpe.json");
  ASSERT_EQ(json["deltas"].size(), 2u);
  // The rotations are exact, and the relative translation carries the noise of two poses: sigma sqrt(2) per
  // axis, RMSE sigma sqrt(6) (relative std of the sample RMSE ~ sqrt(6 / n) / 6, pairs overlap: 6 std).
  const double expected = kSigma * std::sqrt(6.0);
  EXPECT_EQ(json["deltas"][0]["pairs"], kPoses - 1);       // every pose and the next
  EXPECT_EQ(json["deltas"][1]["pairs"], kPoses - 30);      // every pose and the one 1 s = 30 frames later
  for (const auto& delta : json["deltas"]) {
    EXPECT_NEAR(delta["translation_m"]["rmse"].get<double>(), expected, 6.0 * expected * std::sqrt(6.0 / kPoses) / 6.0);
    EXPECT_LT(delta["rotation_deg"]["max"].get<double>(), 1e-5);  // quaternions written with 9 digits
  }
  EXPECT_EQ(json["deltas"][1]["unit"], "s");
  // More deltas; a malformed one is a usage error.
  const auto more = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " +
                                                   Quote(dir_ / "estimate.txt") + " --delta 10f --delta 0.5s");
  ASSERT_EQ(more.exit_code, 0) << more.output;
  EXPECT_THAT(more.output, HasSubstr("0.5s"));
  for (const char* bad : {"10", "1.5f", "-1s", "xs"}) {
    const auto run_bad = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " +
                                                        Quote(dir_ / "estimate.txt") + " --delta " + bad);
    EXPECT_EQ(run_bad.exit_code, 2) << bad << ": " << run_bad.output;
    EXPECT_THAT(run_bad.output, HasSubstr("--delta")) << bad;
  }
}

TEST_F(EvaluateTrajectory, RpeWithNoPairIsNotApplicableAndWithNoneAtAllAnError) {
  // 100 s on a 20 s trajectory: no pair. Beside 1f the row is n/a (null in the JSON), not zeros.
  auto run = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " + Quote(dir_ / "estimate.txt") +
                                            " --delta 1f --delta 100s --json " + Quote(dir_ / "rpe.json"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("n/a"));
  const nlohmann::json json = ReadJson(dir_ / "rpe.json");
  ASSERT_EQ(json["deltas"].size(), 2u);
  EXPECT_EQ(json["deltas"][0]["pairs"], kPoses - 1);
  EXPECT_EQ(json["deltas"][1]["pairs"], 0);
  EXPECT_TRUE(json["deltas"][1]["translation_m"].is_null());
  EXPECT_TRUE(json["deltas"][1]["rotation_deg"].is_null());
  // Only 100 s: nothing measured at all, one message naming the estimate, exit 1, nothing written.
  const fs::path out = dir_ / "none.json";
  run = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " + Quote(dir_ / "estimate.txt") +
                                       " --delta 100s --json " + Quote(out));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr((dir_ / "estimate.txt").string()));
  EXPECT_THAT(run.output, HasSubstr("no RPE pair"));
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(EvaluateTrajectory, JsonOnStdoutLeavesTheTableOnStderr) {
  const fs::path out = dir_ / "stdout.json", err = dir_ / "stderr.txt";
  const std::string command =
      fmt::format("'{}' ate {} {} --json - > {} 2> {}", (testing::ToolsDir() / "hdrslam-evaluate").string(),
                  Quote(dir_ / "groundtruth.txt"), Quote(dir_ / "estimate.txt"), Quote(out), Quote(err));
  ASSERT_EQ(std::system(command.c_str()), 0);
  EXPECT_EQ(ReadJson(out)["associated"], kPoses);
  EXPECT_THAT(ReadText(err), HasSubstr("ATE [m]"));
}

TEST_F(EvaluateTrajectory, BadInputNamesTheFileAndWritesNothing) {
  const fs::path json = dir_ / "out.json";
  auto run = RunToolCommand("evaluate", "ate " + Quote(dir_ / "missing.txt") + " " + Quote(dir_ / "estimate.txt") +
                                            " --json " + Quote(json));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr((dir_ / "missing.txt").string()));
  // A malformed line: the message names the file and the line.
  std::string text = ReadText(dir_ / "estimate.txt");
  const std::size_t third_line = text.find('\n', text.find('\n') + 1) + 1;  // lines 1 and 2 are comments
  text.insert(third_line, "1000.1 1 2 3 0 0 0\n");
  WriteText(dir_ / "broken.txt", text);
  run = RunToolCommand("evaluate", "rpe " + Quote(dir_ / "groundtruth.txt") + " " + Quote(dir_ / "broken.txt") +
                                       " --json " + Quote(json) + " --plot " + Quote(dir_ / "plots"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr(testing::Loc(dir_ / "broken.txt", 3))) << run.output;
  // Timestamps that associate with nothing: one message, exit 1.
  std::vector<StampedPose> late = truth_;
  for (StampedPose& p : late) p.timestamp += 500.0;
  WriteTumTrajectory(dir_ / "late.txt", late);
  run = RunToolCommand("evaluate", "ate " + Quote(dir_ / "groundtruth.txt") + " " + Quote(dir_ / "late.txt") +
                                       " --json " + Quote(json));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("0 poses associated"));
  EXPECT_FALSE(fs::exists(json));
  EXPECT_FALSE(fs::exists(dir_ / "plots"));
  EXPECT_EQ(testing::ListFiles(dir_.path()).size(), 4u);  // the inputs; no temporaries
}

// U(I) = I^2 per channel, scaled by `scale`, as the text format (the reader normalises each row); G at
// `raised_level` raised to the next level's value (the largest change that keeps the row monotone).
std::string QuadraticCrf(const std::array<double, 3>& scale, int raised_level = -1) {
  std::string text = "valid_range 1 254\n";
  for (int c = 0; c < 3; ++c) {
    for (int i = 0; i < 256; ++i) {
      double u = scale[c] * i * i;
      if (c == 1 && i == raised_level) u = scale[c] * (i + 1) * (i + 1);
      text += fmt::format("{}{}", u, i < 255 ? " " : "\n");
    }
  }
  return text;
}

// U(I) = I^2 up to level 200, then 200^2 + k_c (I^2 - 200^2) per channel, with valid_range 1 254.
std::string KinkedQuadraticCrf(const std::array<double, 3>& k) {
  std::string text = "valid_range 1 254\n";
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < 256; ++i) {
      const double u = i <= 200 ? i * i : 200.0 * 200.0 + k[c] * (i * i - 200.0 * 200.0);
      text += fmt::format("{}{}", u, i < 255 ? " " : "\n");
    }
  return text;
}

TEST(EvaluateCalibration, CrfScaledPerChannelIsZeroAndABumpIsItsSize) {
  TempDir dir;
  // The reader divides each row by its value at HI, so a scale written into a row does not survive; one that
  // does: the truth valid 1..200 (U = I^2 / 200^2 there), the candidate valid 1..254 with rows that differ per
  // channel above 200 only, so that on the common levels 1..200 it reads I^2 / U_c(254), with
  // U_c(254) = 200^2 + k_c (254^2 - 200^2). The least-squares scale onto the truth is then exactly
  // U_c(254) / 200^2 and the error 0.
  std::string truth_text = QuadraticCrf({1.0, 1.0, 1.0});
  truth_text.replace(0, truth_text.find('\n'), "valid_range 1 200");
  WriteText(dir / "truth.txt", truth_text);
  const std::array<double, 3> k = {0.5, 3.0, 7.0};
  WriteText(dir / "scaled.txt", KinkedQuadraticCrf(k));
  auto run = RunToolCommand("evaluate", "crf " + Quote(dir / "scaled.txt") + " " + Quote(dir / "truth.txt") +
                                            " --json " + Quote(dir / "crf.json") + " --plot " + Quote(dir / "plots"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  nlohmann::json json = ReadJson(dir / "crf.json");
  EXPECT_EQ(json["levels"][0], 1);
  EXPECT_EQ(json["levels"][1], 200);
  // k = 0.5, 3, 7: U(254) = 40000 + k 24516 = 52258, 113548, 211612; scales 1.30645, 2.8387, 5.2903.
  const std::array<double, 3> scales = {52258.0 / 40000.0, 113548.0 / 40000.0, 211612.0 / 40000.0};
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(json["scale"][c].get<double>(), scales[c], 1e-12 * scales[c]) << c;
    EXPECT_LT(json["max_relative"][c].get<double>(), 1e-12) << c;
    EXPECT_LT(json["rms_relative"][c].get<double>(), 1e-12) << c;
  }
  EXPECT_THAT(run.output, HasSubstr("2.8387"));
  EXPECT_TRUE(fs::exists(dir / "plots" / "crf.png"));
  WriteText(dir / "truth.txt", QuadraticCrf({1.0, 1.0, 1.0}));
  // G at level 100 raised by 101^2 - 100^2 = 201, 0.31% of the true range U(254) - U(1): the max error is
  // that (the scale fit moves the other levels by ~1e-5 of the range), R and B stay exact.
  WriteText(dir / "bump.txt", QuadraticCrf({1.0, 1.0, 1.0}, 100));
  run = RunToolCommand("evaluate", "crf " + Quote(dir / "bump.txt") + " " + Quote(dir / "truth.txt") + " --json " +
                                       Quote(dir / "crf.json") + " --overwrite");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  json = ReadJson(dir / "crf.json");
  EXPECT_NEAR(json["max_relative"][1].get<double>(), 201.0 / (254.0 * 254.0 - 1.0), 1e-4);
  EXPECT_LT(json["max_relative"][0].get<double>(), 1e-12);
  EXPECT_THAT(run.output, HasSubstr("max error"));
  // A decreasing row: the reader's message, naming the file and line.
  std::string broken = QuadraticCrf({1.0, 1.0, 1.0});
  broken.replace(broken.find(" 16 "), 4, " 99 ");
  WriteText(dir / "broken.txt", broken);
  run = RunToolCommand("evaluate", "crf " + Quote(dir / "broken.txt") + " " + Quote(dir / "truth.txt"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr((dir / "broken.txt").string()));
}

TEST(EvaluateCalibration, VignettingRmsIsTheInjectedNoise) {
  TempDir dir;
  const int width = 160, height = 120;
  cv::Mat truth(height, width, CV_32FC3), noisy(height, width, CV_32FC3);
  std::mt19937 rng(5);
  const double sigma = 0.01;
  std::normal_distribution<float> noise(0.0f, static_cast<float>(sigma));
  // A radial falloff, 1 at pixel (80, 60); the noisy copy is v (1 - |n|) with n ~ N(0, sigma^2), so that it
  // stays within (0, 1] (maps have maximum 1), except at the peak, kept at 1. RMS of |n| is sigma too.
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const float r2 = (std::pow(x - 80.0f, 2.0f) + std::pow(y - 60.0f, 2.0f)) / (100.0f * 100.0f);
      const float v = 1.0f / (1.0f + 0.5f * r2);
      truth.at<cv::Vec3f>(y, x) = cv::Vec3f(v, v, v);
      for (int c = 0; c < 3; ++c)
        noisy.at<cv::Vec3f>(y, x)[c] = x == 80 && y == 60 ? 1.0f : v * (1.0f - std::abs(noise(rng)));
    }
  WriteVignetting(dir / "truth.exr", VignettingMap(truth));
  WriteVignetting(dir / "noisy.exr", VignettingMap(noisy));
  auto run = RunToolCommand("evaluate", "vignetting " + Quote(dir / "noisy.exr") + " " + Quote(dir / "truth.exr") +
                                            " --json " + Quote(dir / "v.json") + " --plot " + Quote(dir / "plots"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json json = ReadJson(dir / "v.json");
  // The sample RMS of n = 19200 N(0, sigma^2) has a relative std of 1 / sqrt(2 n) (0.5%): 4 std.
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(json["rms_relative"][c].get<double>(), sigma, 4.0 * sigma / std::sqrt(2.0 * width * height));
  EXPECT_TRUE(fs::exists(dir / "plots" / "vignetting_error.png"));
  // A map of another size: the message names the candidate.
  WriteVignetting(dir / "small.exr", VignettingMap::Uniform(80, 60));
  run = RunToolCommand("evaluate", "vignetting " + Quote(dir / "small.exr") + " " + Quote(dir / "truth.exr"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr((dir / "small.exr").string()));
}

// A horizontal radiance gradient over 3 decades, through the s-curve model at 1, 2, 4 and 8 ms, 8-bit levels.
fs::path WriteStack(const TempDir& dir, const CameraResponseModel& model) {
  const int width = 200, height = 20;
  std::string list;
  for (const double exposure_ms : {1.0, 2.0, 4.0, 8.0}) {
    cv::Mat image(height, width, CV_8UC3);
    for (int x = 0; x < width; ++x) {
      const double radiance = 0.005 * std::pow(1000.0, x / (width - 1.0));
      for (int c = 0; c < 3; ++c) {
        const double level = std::round(255.0 * model.channels[c].Forward(exposure_ms * radiance));
        for (int y = 0; y < height; ++y) image.at<cv::Vec3b>(y, x)[c] = static_cast<std::uint8_t>(level);
      }
    }
    const std::string name = fmt::format("t{:g}.png", exposure_ms);
    WriteImage(dir / name, image);
    list += fmt::format("{} {}\n", name, exposure_ms);
  }
  WriteText(dir / "stack.txt", list);
  return dir / "stack.txt";
}

TEST(EvaluateCalibration, StackIsConsistentWithTheTrueCrfAndOffByAKnownRatioWithADistortedOne) {
  TempDir dir;
  const CameraResponseModel model = BuiltinResponseModel("s-curve");
  const fs::path list = WriteStack(dir, model);
  const InverseResponse truth = model.ToInverseResponse();
  WriteInverseResponse(dir / "crf_true.txt", truth);
  // U' = U^1.2: neighbouring exposures (2x apart) then recover radiance 2^0.2 apart (ratio = 2^1.2 / 2).
  InverseResponse::Table distorted = truth.Normalized().table();
  for (auto& row : distorted)
    for (double& u : row) u = std::pow(u, 1.2);
  WriteInverseResponse(dir / "crf_distorted.txt", InverseResponse(distorted, truth.valid_min(), truth.valid_max()));

  auto run = RunToolCommand("evaluate", "stack " + Quote(list) + " --crf " + Quote(dir / "crf_true.txt") +
                                            " --json " + Quote(dir / "true.json") + " --plot " + Quote(dir / "plots"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  nlohmann::json json = ReadJson(dir / "true.json");
  ASSERT_EQ(json["pairs"].size(), 3u);
  // With the true CRF only the 8-bit rounding differs. Half a level changes ln U by at most
  // 0.5 / (255 b y (1 - y)) on the s-curve (y = level / 255), so a pixel's difference is at most the sum of
  // that over its two images (max over channels); the tool's median and p90 stay below the bound's. Rounding
  // errors are symmetric, so the median ratios sit within 0.5% of 1.
  std::vector<float> bounds;
  for (const double exposure_ms : {1.0, 2.0, 4.0}) {
    const cv::Mat a = ReadImage(dir / fmt::format("t{:g}.png", exposure_ms));
    const cv::Mat b = ReadImage(dir / fmt::format("t{:g}.png", 2 * exposure_ms));
    for (int x = 0; x < a.cols; ++x) {
      float bound = 0.0f;
      bool valid = true;
      for (int c = 0; c < 3; ++c) {
        float sum = 0.0f;
        for (const cv::Mat* image : {&a, &b}) {
          const int level = image->at<cv::Vec3b>(0, x)[c];
          valid = valid && level >= truth.valid_min() && level <= truth.valid_max();
          const double y = level / 255.0;
          sum += static_cast<float>(0.5 / (255.0 * model.channels[c].b * y * (1.0 - y)));
        }
        bound = std::max(bound, sum);
      }
      if (valid) bounds.insert(bounds.end(), a.rows, bound);
    }
  }
  std::sort(bounds.begin(), bounds.end());
  const double median_bound = bounds[bounds.size() / 2], p90_bound = bounds[bounds.size() * 9 / 10];
  EXPECT_LT(json["median"].get<double>(), median_bound) << run.output;
  EXPECT_LT(json["p90"].get<double>(), p90_bound) << run.output;
  EXPECT_LT(json["worst_ratio_deviation"].get<double>(), 0.005) << run.output;
  EXPECT_TRUE(fs::exists(dir / "plots" / "stack_histogram.png"));

  run = RunToolCommand("evaluate", "stack " + Quote(list) + " --crf " + Quote(dir / "crf_distorted.txt") +
                                       " --json " + Quote(dir / "distorted.json"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  json = ReadJson(dir / "distorted.json");
  const double ratio = std::pow(2.0, 0.2);
  for (const auto& pair : json["pairs"])
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(pair["median_ratio"][c].get<double>(), ratio, 0.01) << run.output;
  // Each pixel's difference is 2 (r - 1) / (r + 1) plus its rounding, which the bound above limits.
  EXPECT_NEAR(json["median"].get<double>(), 2.0 * (ratio - 1.0) / (ratio + 1.0), median_bound) << run.output;
  // A list naming a missing image: the list file and line.
  WriteText(dir / "bad.txt", "t1.png 1\nmissing.png 2\nt4.png 4\n");
  run = RunToolCommand("evaluate", "stack " + Quote(dir / "bad.txt") + " --crf " + Quote(dir / "crf_true.txt"));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr(testing::Loc(dir / "bad.txt", 2))) << run.output;
}

TEST(EvaluateColour, ARecordingsModelGetsTheLibrarysNumbers) {
  TempDir dir;
  const fs::path camera = dir / "camera_small.yaml";
  WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
  const fs::path seq = dir / "seq", model = dir / "model" / "model.ply";
  auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(camera) +
                                           " --duration 0.5 --fps 20 --texel 0.03 --controller fixed --exposure 8 -o " +
                                           Quote(seq));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  run = RunToolCommand("reconstruct", "-q " + Quote(seq) + " -o " + Quote(dir / "model") + " --world groundtruth --all");
  ASSERT_EQ(run.exit_code, 0) << run.output;

  run = RunToolCommand("evaluate", "colour " + Quote(model) + " --sequence " + Quote(seq) + " --json " +
                                       Quote(dir / "colour.json") + " --plot " + Quote(dir / "plots"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("valid-colour completeness"));
  EXPECT_THAT(run.output, HasSubstr("bright"));
  const nlohmann::json json = ReadJson(dir / "colour.json");

  // The same scene (the recording's truth and texel) and seen surface (its poses, camera and the simulated
  // sensor's depth limits) through the library, as reconstruct_bench computes them.
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.03;
  const Scene scene(ReadSceneYaml(seq / "truth" / "scene.yaml"), scene_options);
  std::vector<Eigen::Isometry3d> poses;
  for (const StampedPose& p : ReadTumTrajectory(seq / "groundtruth.txt")) poses.push_back(p.world_from_camera);
  SeenSurfaceOptions seen_options;
  seen_options.min_depth_m = 0.4, seen_options.max_depth_m = 5.0, seen_options.max_incidence_deg = 75.0;
  const SeenSurface seen = SampleSeenSurface(scene, ReadCameraYaml(seq / "camera.yaml"), poses, seen_options);
  const ModelSamples samples = ModelSamplesFromPly(ReadSurfelPly(model));
  const RadianceErrorResult error = RadianceError(scene, samples);
  const CompletenessResult completeness = ValidColourCompleteness(seen, samples);
  EXPECT_GT(error.evaluated, 1000u);
  EXPECT_DOUBLE_EQ(json["radiance_error"]["median"].get<double>(), error.median);
  EXPECT_DOUBLE_EQ(json["radiance_error"]["p90"].get<double>(), error.p90);
  EXPECT_DOUBLE_EQ(json["colour_completeness"]["completeness"].get<double>(), completeness.completeness);
  // A fixed 8 ms exposure of the office: the window is always overexposed, so some surfels are never valid.
  EXPECT_GT(json["never_valid_fraction"].get<double>(), 0.0);
  EXPECT_LT(json["surface_distance_m"]["median"].get<double>(), 0.01);
  EXPECT_EQ(json["classes"].size(), 3u);
  for (const char* plot : {"colour_error_histogram.png", "surface_distance_histogram.png"})
    EXPECT_TRUE(fs::exists(dir / "plots" / plot)) << plot;

  // Without poses: no completeness, the rest as before; an unknown scene names itself.
  run = RunToolCommand("evaluate", "colour " + Quote(model) + " --truth " + Quote(seq / "truth" / "scene.yaml") +
                                       " --texel 0.03 --json " + Quote(dir / "no_poses.json"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json no_poses = ReadJson(dir / "no_poses.json");
  EXPECT_FALSE(no_poses.contains("colour_completeness"));
  EXPECT_DOUBLE_EQ(no_poses["radiance_error"]["median"].get<double>(), error.median);
  run = RunToolCommand("evaluate", "colour " + Quote(model) + " --truth builtin:nowhere");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("nowhere"));

  // The model moved by 1 m (diagonally, so that floor and walls all leave their planes): not in the truth's
  // world frame, so most valid surfels have no true surface within the tolerance. No zeros: exit 1, one message
  // naming the model with the hint, nothing written.
  SurfelPlyData moved = ReadSurfelPly(model);
  const Eigen::Vector3f shift = Eigen::Vector3f(1.0f, 1.0f, 1.0f).normalized();
  for (std::size_t i = 0; i < moved.x.size(); ++i) {
    moved.x[i] += shift.x();
    moved.y[i] += shift.y();
    moved.z[i] += shift.z();
  }
  const fs::path moved_model = dir / "moved.ply", moved_json = dir / "moved.json";
  WriteSurfelPly(moved_model, moved);
  run = RunToolCommand("evaluate", "colour " + Quote(moved_model) + " --truth " + Quote(seq / "truth" / "scene.yaml") +
                                       " --texel 0.03 --json " + Quote(moved_json));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr(moved_model.string()));
  EXPECT_THAT(run.output, HasSubstr("was it reconstructed with --world groundtruth?"));
  EXPECT_FALSE(fs::exists(moved_json));
}

}  // namespace
}  // namespace hdrslam
