// hdrslam-export end to end: a fixed-exposure recording of the simulator's office, reconstructed, exported at the
// first camera pose; the figure-4 saturation preview must be red where the recording's window is overexposed.
// Bad input: a PLY missing a property, a pose file with NaN, an existing output.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "hdrslam/export/previews.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/mesh_ply.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/trajectory.h"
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

// One recording and model for every test in this file (recording and reconstructing take seconds).
class ExportTool : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const fs::path camera = *dir_ / "camera_small.yaml";
    WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
    const fs::path seq = *dir_ / "seq";
    auto run = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(camera) +
                                             " --duration 0.5 --fps 20 --texel 0.03 --controller fixed --exposure " +
                                             std::to_string(kExposureMs) + " -o " + Quote(seq));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    run = RunToolCommand("reconstruct", "-q " + Quote(seq) + " -o " + Quote(*dir_ / "model") + " --world groundtruth --all");
    ASSERT_EQ(run.exit_code, 0) << run.output;
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path Seq() { return *dir_ / "seq"; }
  static fs::path Model() { return *dir_ / "model" / "model.ply"; }
  static fs::path Camera() { return *dir_ / "camera_small.yaml"; }
  static constexpr double kExposureMs = 8.0;
  static TempDir* dir_;
};
TempDir* ExportTool::dir_ = nullptr;

TEST_F(ExportTool, SaturationPreviewIsRedWhereTheWindowWasOverexposed) {
  TempDir out;
  // The first frame's true pose (the model is in the ground truth's frame), as a one-line TUM file.
  const Sequence sequence = ReadSequence(Seq());
  ASSERT_TRUE(sequence.frames.front().world_from_camera);
  WriteTumTrajectory(out / "pose.txt", {{sequence.frames.front().timestamp, *sequence.frames.front().world_from_camera}});
  const auto run = RunToolCommand("export", Quote(Model()) + " -o " + Quote(out / "export") + " --poses " +
                                                Quote(out / "pose.txt") + " --camera " + Quote(Camera()));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  for (const char* name : {"model.ply", "views.txt", "view_000.exr", "view_000_exposure.png",
                           "view_000_saturation.png", "view_000_confidence.png"})
    EXPECT_TRUE(fs::exists(out / "export" / name)) << name;

  const cv::Mat frame = ReadRgb8(sequence.frames.front().rgb);
  const cv::Mat preview = ReadRgb8(out / "export" / "view_000_saturation.png");
  ASSERT_EQ(preview.size(), frame.size());
  // Pixels the camera saw overexposed in all three channels (the window at this exposure) and pixels it saw
  // well exposed; of those the model renders (not black), the first must be mostly red, the second hardly ever.
  int over = 0, over_red = 0, good = 0, good_red = 0;
  for (int v = 0; v < frame.rows; ++v)
    for (int u = 0; u < frame.cols; ++u) {
      const cv::Vec3b level = frame.at<cv::Vec3b>(v, u), p = preview.at<cv::Vec3b>(v, u);
      if (p == kPreviewEmpty) continue;
      const bool red = p == kPreviewOverexposed;
      if (level[0] == 255 && level[1] == 255 && level[2] == 255) ++over, over_red += red;
      const int hi = std::max({level[0], level[1], level[2]}), lo = std::min({level[0], level[1], level[2]});
      if (lo >= 20 && hi <= 230) ++good, good_red += red;
    }
  ASSERT_GT(over, 50) << "the window should be in the first view and overexposed at " << kExposureMs << " ms";
  ASSERT_GT(good, 1000);
  EXPECT_GT(over_red, 0.8 * over) << over_red << " of " << over;
  EXPECT_LT(good_red, 0.02 * good) << good_red << " of " << good;
}

TEST_F(ExportTool, HelpExplainsTheFlags) {
  const auto run = RunToolCommand("export", "--help");
  EXPECT_EQ(run.exit_code, 0);
  for (const char* flag : {"--poses", "--pose", "--orbit", "--ply", "--exr", "--preview", "--tonemap", "--overwrite",
                           "--box", "--states", "--min-confidence", "--float", "--ascii", "merge"})
    EXPECT_THAT(run.output, HasSubstr(flag));
}

TEST_F(ExportTool, AMissingPlyPropertyIsNamedWithItsLine) {
  TempDir out;
  // model.ply without its `radius` property line (header line 12 of docs/formats.md's example layout).
  std::ifstream in(Model(), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t at = bytes.find("property float radius\n");
  ASSERT_NE(at, std::string::npos);
  bytes.erase(at, std::string("property float radius\n").size());
  const int line = static_cast<int>(std::count(bytes.begin(), bytes.begin() + static_cast<long>(at), '\n')) + 1;
  std::ofstream(out / "broken.ply", std::ios::binary) << bytes;
  const auto run = RunToolCommand("export", Quote(out / "broken.ply") + " -o " + Quote(out / "export") + " --orbit 1");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr(testing::Loc(out / "broken.ply", line)));
  EXPECT_THAT(run.output, HasSubstr("property float radius"));
  EXPECT_TRUE(!fs::exists(out / "export") || testing::ListFiles(out / "export").empty());
}

TEST_F(ExportTool, APoseFileWithNanIsNamedWithItsLine) {
  TempDir out;
  WriteText(out / "poses.txt", "# timestamp tx ty tz qx qy qz qw\n0.0 0 0 0 0 0 0 1\n0.1 0 nan 0 0 0 0 1\n");
  auto run = RunToolCommand("export", Quote(Model()) + " -o " + Quote(out / "export") + " --poses " +
                                          Quote(out / "poses.txt"));
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_THAT(run.output, HasSubstr(testing::Loc(out / "poses.txt", 3)));
  EXPECT_TRUE(!fs::exists(out / "export") || testing::ListFiles(out / "export").empty());
  run = RunToolCommand("export", Quote(Model()) + " -o " + Quote(out / "export") + " --pose 0 0 nan 0 0 0 1");
  EXPECT_EQ(run.exit_code, 2) << run.output;
  EXPECT_THAT(run.output, HasSubstr("--pose"));
}

TEST_F(ExportTool, AnExistingOutputIsRefusedUnlessOverwrite) {
  TempDir out;
  const std::string args = Quote(Model()) + " -o " + Quote(out / "export") + " --ply --ascii";
  ASSERT_EQ(RunToolCommand("export", args).exit_code, 0);
  const std::string before = ReadText(out / "export" / "model.ply");
  auto run = RunToolCommand("export", args + " --min-confidence 1");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr((out / "export" / "model.ply").string() + ": exists"));
  EXPECT_EQ(ReadText(out / "export" / "model.ply"), before);
  run = RunToolCommand("export", args + " --min-confidence 1 --overwrite");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(ReadText(out / "export" / "model.ply"), before);  // fewer surfels: the invalid ones dropped
  EXPECT_THAT(ReadText(out / "export" / "model.ply"), HasSubstr("format ascii 1.0"));
}

// hdrslam-export mesh: mesh.ply (read back by the mesh reader) and mesh_report.json; an existing mesh.ply is refused
// without --overwrite and kept; a model that is not a surfel PLY is named and leaves no OUTDIR.
TEST_F(ExportTool, MeshWritesTheMeshAndItsReport) {
  const fs::path model = *dir_ / "model/model.ply", out = *dir_ / "mesh_out";
  auto run = RunToolCommand("export", "-q mesh " + Quote(model) + " -o " + Quote(out) + " --voxel 0.01");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const ColouredMesh mesh = ReadColouredMeshPly(out / "mesh.ply");
  EXPECT_GT(mesh.triangles.size(), 100u);
  EXPECT_THAT(ReadText(out / "mesh_report.json"), HasSubstr("\"far_area_fraction\""));
  // hdrslam-evaluate mesh against the recording's truth: the mesh of a 0.5 s, 160x120 recording lies within a
  // voxel (1 cm) of the true surface at the median, and covers part of the seen surface.
  run = RunToolCommand("evaluate", "-q mesh " + Quote(out / "mesh.ply") + " --sequence " + Quote(*dir_ / "seq") +
                                       " --samples 20000 --json " + Quote(*dir_ / "mesh_eval.json"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const nlohmann::json eval = nlohmann::json::parse(ReadText(*dir_ / "mesh_eval.json"));
  EXPECT_LT(eval["surface_distance_m"]["median"].get<double>(), 0.01) << eval.dump();
  EXPECT_GT(eval["completeness"]["completeness"].get<double>(), 0.2) << eval.dump();
  EXPECT_EQ(eval["samples"].get<int>(), 20000);
  const auto before = fs::last_write_time(out / "mesh.ply");
  run = RunToolCommand("export", "-q mesh " + Quote(model) + " -o " + Quote(out));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("mesh.ply"));
  EXPECT_THAT(run.output, HasSubstr("--overwrite"));
  EXPECT_EQ(fs::last_write_time(out / "mesh.ply"), before);
  run = RunToolCommand("export", "-q mesh " + Quote(model) + " -o " + Quote(out) + " --overwrite --voxel 0.01");
  EXPECT_EQ(run.exit_code, 0) << run.output;
  // --texture with --render-poses: the OBJ, the atlas and one render per recorded pose; renders need a texture.
  run = RunToolCommand("export", "-q mesh " + Quote(model) + " -o " + Quote(*dir_ / "textured") + " --voxel 0.01 " +
                                     "--texture 512 --render-poses " + Quote(*dir_ / "seq/groundtruth.txt") +
                                     " --camera " + Quote(*dir_ / "seq/camera.yaml"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  for (const char* name : {"mesh.obj", "mesh.mtl", "texture.exr", "texture.png", "render_000.exr", "render_000.png"})
    EXPECT_TRUE(fs::exists(*dir_ / "textured" / name)) << name;
  const nlohmann::json report = nlohmann::json::parse(ReadText(*dir_ / "textured/mesh_report.json"));
  EXPECT_EQ(report["renders"].dump(), std::to_string(ReadTumTrajectory(*dir_ / "seq/groundtruth.txt").size()));
  EXPECT_EQ(report["atlas"]["size"].dump(), "512");
  run = RunToolCommand("export", "-q mesh " + Quote(model) + " -o " + Quote(*dir_ / "untextured") +
                                     " --render-poses " + Quote(*dir_ / "seq/groundtruth.txt") + " --camera " +
                                     Quote(*dir_ / "seq/camera.yaml"));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("--texture"));
  EXPECT_FALSE(fs::exists(*dir_ / "untextured"));
  WriteText(*dir_ / "not_a_model.ply", "ply\nformat ascii 1.0\nend_header\n");
  run = RunToolCommand("export", "-q mesh " + Quote(*dir_ / "not_a_model.ply") + " -o " + Quote(*dir_ / "mesh_bad"));
  EXPECT_NE(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("not_a_model.ply"));
  EXPECT_FALSE(fs::exists(*dir_ / "mesh_bad"));
}

}  // namespace
}  // namespace hdrslam
