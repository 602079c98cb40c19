// hdrslam-reconstruct end to end on sequences hdrslam-capture records from the simulator: the outputs and their
// formats, the atomic OUTDIR, and the documented behaviour on bad input; and hdrslam-capture --controller map.
#include <gtest/gtest.h>

#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/klg.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/trajectory.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

fs::path SmallCamera(const TempDir& dir) {
  const fs::path path = dir / "camera_small.yaml";
  WriteCameraYaml(path, testing::ScaledCamera(160, 120));
  return path;
}

// 0.5 s of the office at 20 frames/s (11 frames) with the camera's auto exposure.
fs::path Record(const TempDir& dir, const std::string& name, const std::string& controller = "--controller auto") {
  const fs::path seq = dir / name;
  const auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(SmallCamera(dir)) +
                                                 " --duration 0.5 --fps 20 --texel 0.03 " + controller +
                                                 " -o " + Quote(seq));
  EXPECT_EQ(run.exit_code, 0) << run.output;
  return seq;
}

nlohmann::json ReadJson(const fs::path& path) { return nlohmann::json::parse(ReadText(path)); }

// OUTDIR's trajectory has the sequence's 11 frames, each within `tolerance_m` of groundtruth.txt.
void ExpectOnTheTruth(const fs::path& out, const fs::path& seq, double tolerance_m) {
  const auto estimated = ReadTumTrajectory(out / "trajectory.txt");
  const auto truth = ReadTumTrajectory(seq / "groundtruth.txt");
  ASSERT_EQ(estimated.size(), 11u);
  for (const auto& pose : estimated) {
    const auto t = NearestPose(truth, pose.timestamp, 0.001);
    ASSERT_TRUE(t.has_value());
    EXPECT_LT((t->world_from_camera.translation() - pose.world_from_camera.translation()).norm(), tolerance_m);
  }
}

TEST(ReconstructTool, WritesModelTrajectoryAndReport) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const fs::path out = dir / "out";
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out) + " --world groundtruth");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_FALSE(fs::exists(dir / "out.partial"));
  const nlohmann::json report = ReadJson(out / "report.json");
  EXPECT_EQ(report["summary"]["frames"], 11);
  EXPECT_EQ(report["summary"]["frames_fused"], 11);
  // CPU time of the processing: some, and at most the cores' share of its wall-clock time (a little slack for
  // the clocks' resolution).
  const double cpu_s = report["summary"]["cpu_seconds"].get<double>();
  EXPECT_GT(cpu_s, 0.0);
  EXPECT_LE(cpu_s, report["summary"]["seconds"].get<double>() * std::thread::hardware_concurrency() + 0.05);
  EXPECT_EQ(report["frames"].size(), 11u);
  // Allocated bytes per live surfel: the 48 of payload, plus the growth slack (1/16 of the size and at least
  // 4096 slots: SurfelMap::ReserveForGrowth) and the tombstones (below 1/16 of the slots: SurfelMap::Remove).
  const double surfels = report["summary"]["surfels"].get<double>();
  EXPECT_EQ(report["summary"]["map_bytes"].get<double>(), 48.0 * surfels);
  EXPECT_GT(report["summary"]["bytes_per_surfel"].get<double>(), 48.0);
  EXPECT_LE(report["summary"]["bytes_per_surfel"].get<double>(), 48.0 * (17.0 / 15.0 + 4096.0 / surfels) + 1e-9);
  EXPECT_GT(report["summary"]["bookkeeping_bytes_per_surfel"].get<double>(), 0.0);
  EXPECT_LE(report["summary"]["bookkeeping_bytes_per_surfel"].get<double>(), 2.0);
  // 11 frames of 160x120: not every surfel is stable yet (weight >= 3), so only some are written.
  EXPECT_GT(report["summary"]["surfels"].get<int>(), 5000);
  EXPECT_GT(report["summary"]["surfels_written"].get<int>(), 100);
  EXPECT_LT(report["summary"]["surfels_written"].get<int>(), report["summary"]["surfels"].get<int>());
  EXPECT_TRUE(report["frames"][3]["ms"].contains("predict"));
  // The trajectory is in the ground truth's frame (--world groundtruth): within a centimetre of it.
  ExpectOnTheTruth(out, seq, 0.01);
  // The PLY header carries exactly the properties, in order.
  const std::string ply = ReadText(out / "model.ply");
  const std::string header = ply.substr(0, ply.find("end_header"));
  std::string expected_properties;
  for (const char* p : {"float x", "float y", "float z", "float nx", "float ny", "float nz", "float radius",
                        "float weight", "float color_confidence", "float radiance_r", "float radiance_g",
                        "float radiance_b", "uchar red", "uchar green", "uchar blue", "uchar color_state",
                        "float exposure_min_ms", "float exposure_max_ms", "uint32 last_seen"})
    expected_properties += std::string("property ") + p + "\n";
  EXPECT_NE(header.find("format binary_little_endian 1.0"), std::string::npos) << header;
  EXPECT_NE(header.find(expected_properties), std::string::npos) << header;
}

// --poses groundtruth.txt: every frame fused at its true pose, no tracking; the report says so and lists no loop
// closure; a poses file that misses the frames is refused naming it. --help lists the loop-closure flags.
TEST(ReconstructTool, FusesAtGivenPosesAndListsTheLoopClosureFlags) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const fs::path out = dir / "out";
  auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out) + " --poses " + Quote(seq / "groundtruth.txt"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json report = ReadJson(out / "report.json");
  EXPECT_EQ(report["summary"]["frames_fused"], 11);
  EXPECT_EQ(report["summary"]["poses"], (seq / "groundtruth.txt").string());
  EXPECT_FALSE(report["summary"]["loop_closure"]["enabled"].get<bool>());
  ExpectOnTheTruth(out, seq, 1e-6);
  const fs::path other = dir / "other.txt";
  WriteText(other, "100.0 0 0 0 0 0 0 1\n");
  run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(dir / "out2") + " --poses " + Quote(other));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.output.find(other.string()), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir / "out2"));
  run = RunToolCommand("reconstruct", "--help");
  for (const char* flag : {"--loop-closure", "--poses", "--odometry-sigma", "--loop-max-residual", "metres",
                           "standard deviations"})
    EXPECT_NE(run.output.find(flag), std::string::npos) << flag;
}

TEST(ReconstructTool, RefusesAnExistingOutputUnlessOverwrite) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const fs::path out = dir / "out";
  fs::create_directories(out);
  WriteText(out / "keep.txt", "mine");
  auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out));
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.output.find(out.string()), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("--overwrite"), std::string::npos) << run.output;
  EXPECT_EQ(ReadText(out / "keep.txt"), "mine");
  run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out) + " --overwrite --max-frames 3");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_FALSE(fs::exists(out / "keep.txt"));
  EXPECT_EQ(ReadJson(out / "report.json")["summary"]["frames"], 3);
}

TEST(ReconstructTool, AnOutputWithATrailingSlashNamesTheSameDirectory) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  // "-o out/", as the README writes it: the partial output is out.partial beside it, not out/.partial inside.
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(dir.path().string() + "/out/") + " --max-frames 3");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_EQ(ReadJson(dir / "out" / "report.json")["summary"]["frames"], 3);
  EXPECT_FALSE(fs::exists(dir / "out.partial"));
  EXPECT_FALSE(fs::exists(dir / "out" / ".partial"));
}

TEST(ReconstructTool, SkipsUnusableFramesWithAWarning) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const Sequence sequence = ReadSequence(seq);
  // Frame 4's depth at the wrong size, frame 7's depth all zero.
  WriteImage(*sequence.frames[4].depth, cv::Mat(60, 80, CV_16U, cv::Scalar(5000)));
  WriteImage(*sequence.frames[7].depth, cv::Mat(120, 160, CV_16U, cv::Scalar(0)));
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(dir / "out"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("skipping frame 4"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("80x60"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("skipping frame 7"), std::string::npos) << run.output;
  const nlohmann::json report = ReadJson(dir / "out" / "report.json");
  EXPECT_EQ(report["summary"]["frames_skipped"], 2);
  EXPECT_EQ(report["summary"]["frames"], 9);
}

TEST(ReconstructTool, BadCalibrationOrInputStopsWithoutOutput) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  // A vignetting map of the wrong size: one message naming it, exit 1, nothing written.
  WriteImage(dir / "small.exr", cv::Mat(30, 40, CV_32FC3, cv::Scalar::all(1.0)));
  auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(dir / "out") + " --vignetting " +
                                               Quote(dir / "small.exr"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("small.exr"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_FALSE(fs::exists(dir / "out.partial"));
  // Exposure lines missing for some frames: ReadSequence names exposure.txt and the line.
  const std::string exposures = ReadText(seq / "exposure.txt");
  WriteText(seq / "exposure.txt", exposures.substr(0, exposures.rfind('\n', exposures.size() - 2) + 1));
  run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(dir / "out"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("exposure.txt"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
  run = RunToolCommand("reconstruct", Quote(dir / "missing") + " -o " + Quote(dir / "out"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("missing"), std::string::npos) << run.output;
}

TEST(ReconstructTool, AnUnreadableFrameMidRunLeavesTheExistingOutputUntouched) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const fs::path out = dir / "out";
  fs::create_directories(out);
  WriteText(out / "keep.txt", "mine");
  const Sequence sequence = ReadSequence(seq);
  const std::string png = ReadText(sequence.frames[5].rgb);
  WriteText(sequence.frames[5].rgb, png.substr(0, png.size() / 3));  // truncated mid-file
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out) + " --overwrite");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find(sequence.frames[5].rgb.filename().string()), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(dir / "out.partial"));
  EXPECT_EQ(ReadText(out / "keep.txt"), "mine");
  EXPECT_EQ(testing::ListFiles(out).size(), 1u);
}

TEST(ReconstructTool, LdrBaselineWithEverySurfelAndPredictions) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  const fs::path out = dir / "out";
  const auto run = RunToolCommand("reconstruct", Quote(seq) + " -o " + Quote(out) +
                                                     " --color ldr --all --predictions --preload --max-frames 4");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json report = ReadJson(out / "report.json");
  EXPECT_EQ(report["colour"], "ldr");
  EXPECT_EQ(report["summary"]["surfels_written"], report["summary"]["surfels"]);  // --all
  EXPECT_EQ(report["summary"]["valid_colour_fraction"].get<double>(), 1.0);     // LDR never flags saturation
  const auto predictions = testing::ListFiles(out / "predictions");
  EXPECT_EQ(predictions.size(), 8u);  // saturation and radiance per frame
  EXPECT_EQ(ReadImage(out / "predictions" / "radiance_000003.exr").size(), cv::Size(160, 120));
}

TEST(ReconstructTool, ReadsElasticFusionLogsAndEstimatesTheirExposures) {
  TempDir dir;
  const fs::path seq = Record(dir, "seq");
  // The recording as ElasticFusion's logger would have written it: millimetre depth, JPEG colour, no exposures.
  const Sequence sequence = ReadSequence(seq);
  KlgWriterOptions options;
  options.format.width = 160;
  options.format.height = 120;
  options.image = KlgImageEncoding::kRaw;  // JPEG artefacts would blur the exposure ratios this test checks
  KlgWriter writer(dir / "seq.klg", options);
  for (const SequenceFrame& frame : sequence.frames) {
    cv::Mat depth_mm;
    ReadImage(*frame.depth).convertTo(depth_mm, CV_16U, 1000.0 / sequence.camera.depth_scale);
    writer.Write(frame.timestamp, ReadRgb8(frame.rgb), depth_mm);
  }
  writer.Close();
  const auto run = RunToolCommand("reconstruct", Quote(dir / "seq.klg") + " -o " + Quote(dir / "out") +
                                                     " --camera " + Quote(dir / "camera_small.yaml") + " --crf " +
                                                     Quote(seq / "truth" / "crf_true.txt") + " --vignetting " +
                                                     Quote(seq / "truth" / "vignetting_true.exr"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json report = ReadJson(dir / "out" / "report.json");
  ASSERT_EQ(report["summary"]["frames_fused"], 11);
  // Exposures are estimated relative to the first frame; the recording's auto exposure knows the truth.
  for (int i = 1; i < 11; ++i) {
    const nlohmann::json& frame = report["frames"][i];
    ASSERT_TRUE(frame["exposure_estimated"].get<bool>());
    // The estimate is of exposure x gain (the auto exposure raises the gain once at its longest exposure).
    const auto effective = [&](int k) { return sequence.frames[k].exposure->exposure_ms * sequence.frames[k].exposure->gain; };
    const double truth = effective(i) / effective(0);
    // A median over the frame's pixels at 160x120: a few percent (shot noise, 8-bit rounding, the model's average).
    EXPECT_NEAR(frame["exposure_ms"].get<double>(), truth, 0.05 * truth) << i;
  }
}

TEST(CaptureTool, MapControllerRunsThePipelineLive) {
  TempDir dir;
  // Starting at the longest exposure it allows (33 ms, motion blur), far too long for the office's window and
  // lamp: the map controller shortens the exposure.
  const fs::path seq = Record(dir, "seq", "--controller map --initial-exposure 30");
  const Sequence sequence = ReadSequence(seq);
  ASSERT_EQ(sequence.frames.size(), 11u);
  EXPECT_EQ(sequence.frames.front().exposure->exposure_ms, 30.0);
  EXPECT_LT(sequence.frames.back().exposure->exposure_ms, 30.0 / 1.25 / 1.25);
}

}  // namespace
}  // namespace hdrslam
