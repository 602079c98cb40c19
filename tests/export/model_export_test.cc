// ExportModel on a model made of surfels with known states: a plane at 2 m facing the camera, its left third
// valid, the middle always overexposed, the right always underexposed. The EXR is read back through
// OpenImageIO (and oiiotool), the previews' colours are checked per region, and the PLY through Open3D.
#include "hdrslam/export/model_export.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>

#include <OpenImageIO/imageio.h>

#include "hdrslam/export/previews.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/interrupt.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::TempDir;

constexpr float kPlaneZ = 2.0f, kSpacing = 0.02f;
const Eigen::Vector3f kRadiance(0.5f, 0.25f, 0.125f);
constexpr double kConfidence = 4.0;
constexpr double kOverShortest = 2.0, kOverLongest = 8.0, kUnderShortest = 3.0, kUnderLongest = 12.0;

// The state of the surfel at x: valid left of -0.45 m, overexposed up to 0.45 m, underexposed beyond.
SurfelPlyColourState StateAt(float x) {
  return x < -0.45f ? SurfelPlyColourState::kValid
                    : x < 0.45f ? SurfelPlyColourState::kOverexposed : SurfelPlyColourState::kUnderexposed;
}

SurfelMap PlaneModel(const Eigen::Vector3f& radiance = kRadiance, double confidence = kConfidence) {
  SurfelMap map;
  for (float y = -1.2f; y <= 1.2f; y += kSpacing)
    for (float x = -1.6f; x <= 1.6f; x += kSpacing) {
      Surfel s;
      s.position = {x, y, kPlaneZ};
      s.normal = {0.0f, 0.0f, -1.0f};
      s.radius = kSpacing;
      s.weight = y < -1.0f ? 5.0f : 20.0f;  // a band of unstable surfels at the top, outside the view
      switch (StateAt(x)) {
        case SurfelPlyColourState::kValid: s.colour = HdrColour::Valid(radiance, confidence); break;
        case SurfelPlyColourState::kOverexposed:
          s.colour = HdrColour::Saturated(ColourState::kOver, kOverLongest);
          FuseColour({ColourState::kOver, {}, 1.0, kOverShortest}, &s.colour);
          break;
        case SurfelPlyColourState::kUnderexposed:
          s.colour = HdrColour::Saturated(ColourState::kUnder, kUnderShortest);
          FuseColour({ColourState::kUnder, {}, 1.0, kUnderLongest}, &s.colour);
          break;
      }
      map.Add(s);
    }
  return map;
}

// 80x60 pixels, f = 60 px: at 2 m the view spans x in [-1.33, 1.33] m, y in [-1, 1] m.
const Intrinsics kIntrinsics{80, 60, 60.0f, 60.0f, 39.5f, 29.5f};

// Column ranges of the three regions in the image (pixel u sees x = (u - 39.5) / 60 x 2 m), one pixel of margin.
bool InValid(int u) { return u <= 24; }
bool InOver(int u) { return u >= 27 && u <= 52; }
bool InUnder(int u) { return u >= 55; }

struct Fixture {
  TempDir dir;
  fs::path model = dir / "model.ply";
  fs::path out = dir / "export";
  Fixture() {
    SurfelPlyOptions ply;
    ply.all = true;
    WriteSurfelPly(model, PlaneModel(), ply);
  }
  ExportOptions Options() const {
    ExportOptions options;
    options.intrinsics = kIntrinsics;
    options.poses = {Eigen::Isometry3d::Identity()};
    return options;
  }
};

std::string RunShell(const std::string& command) {
  std::string output;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return output;
  char buffer[4096];
  while (fgets(buffer, sizeof(buffer), pipe)) output += buffer;
  const int status = pclose(pipe);
  if (status != 0) output += "\nEXIT STATUS " + std::to_string(status);
  return output;
}

TEST(ModelExport, ExrHasTheNamedChannelsWithTheModelsValues) {
  Fixture f;
  const ExportResult result = ExportModel(f.model, f.out, f.Options());
  EXPECT_EQ(result.views, 1);
  const fs::path exr = f.out / "view_000.exr";
  ASSERT_TRUE(fs::exists(exr));

  auto input = OIIO::ImageInput::open(exr.string());
  ASSERT_TRUE(input);
  const OIIO::ImageSpec& spec = input->spec();
  EXPECT_EQ(spec.width, 80);
  EXPECT_EQ(spec.height, 60);
  std::vector<std::string> names(spec.channelnames.begin(), spec.channelnames.end());
  EXPECT_THAT(names, ::testing::UnorderedElementsAreArray(ModelViewExrChannels()));
  std::map<std::string, int> index;
  for (int c = 0; c < spec.nchannels; ++c) {
    index[names[c]] = c;
    // Half by default, Z and confidence float.
    const bool is_float = names[c] == "Z" || names[c] == "confidence";
    EXPECT_EQ(spec.channelformat(c), is_float ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::HALF) << names[c];
  }
  std::vector<float> pixels(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  input->close();
  auto at = [&](int u, int v, const std::string& name) {
    return pixels[(static_cast<std::size_t>(v) * spec.width + u) * spec.nchannels + index.at(name)];
  };
  // Tolerances: the HDR colour's log code (0.034%) and half's 11-bit mantissa (0.05%).
  for (int v = 2; v < 58; v += 5)
    for (int u = 0; u < 80; ++u) {
      SCOPED_TRACE(::testing::Message() << "pixel " << u << "," << v);
      EXPECT_NEAR(at(u, v, "Z"), kPlaneZ, 1e-5);  // a plane facing the camera: the depth is exact
      EXPECT_NEAR(at(u, v, "normal.Z"), -1.0f, 1e-3);
      EXPECT_NEAR(at(u, v, "normal.X"), 0.0f, 1e-3);
      if (InValid(u)) {
        EXPECT_NEAR(at(u, v, "R"), kRadiance.x(), 1e-3 * kRadiance.x());
        EXPECT_NEAR(at(u, v, "G"), kRadiance.y(), 1e-3 * kRadiance.y());
        EXPECT_NEAR(at(u, v, "B"), kRadiance.z(), 1e-3 * kRadiance.z());
        EXPECT_NEAR(at(u, v, "confidence"), kConfidence, 1e-3 * kConfidence);
        EXPECT_EQ(at(u, v, "saturation"), 0.0f);
      } else if (InOver(u)) {  // eq. (5): + the shortest exposure
        EXPECT_EQ(at(u, v, "R"), 0.0f);
        EXPECT_EQ(at(u, v, "confidence"), 0.0f);
        EXPECT_NEAR(at(u, v, "saturation"), kOverShortest, 1e-3 * kOverShortest);
      } else if (InUnder(u)) {  // - the longest
        EXPECT_EQ(at(u, v, "G"), 0.0f);
        EXPECT_NEAR(at(u, v, "saturation"), -kUnderLongest, 1e-3 * kUnderLongest);
      }
    }

  // oiiotool (openimageio-tools) lists every channel.
  const std::string info = RunShell("oiiotool --info -v '" + exr.string() + "'");
  for (const std::string& name : ModelViewExrChannels()) EXPECT_THAT(info, HasSubstr(name)) << info;
  EXPECT_THAT(info, HasSubstr("hdrslam:world_from_camera"));
}

// Issue 19: an ordinary model's colour confidence passes half's largest value, 65504, and the half channel
// stored +Inf (117-195 pixels per 160x120 view of a 21-frame model). Confidence is float now, and a half
// channel whose values pass 65504 (radiance here) is stored as float in that file.
TEST(ModelExport, ExrIsFiniteWhenValuesPassHalfsRange) {
  Fixture f;
  constexpr double kLargeConfidence = 2e5;
  const Eigen::Vector3f bright(1e5f, 0.25f, 0.125f);
  SurfelPlyOptions ply;
  ply.all = true;
  WriteSurfelPly(f.model, PlaneModel(bright, kLargeConfidence), ply);
  ExportOptions options = f.Options();  // half channels, the default
  options.write_ply = options.write_previews = false;
  ExportModel(f.model, f.out, options);

  auto input = OIIO::ImageInput::open((f.out / "view_000.exr").string());
  ASSERT_TRUE(input);
  const OIIO::ImageSpec& spec = input->spec();
  std::vector<float> pixels(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  ASSERT_TRUE(input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  input->close();
  std::map<std::string, int> index, non_finite;
  for (int c = 0; c < spec.nchannels; ++c) index[spec.channelnames[c]] = c;
  for (std::size_t i = 0; i < pixels.size(); ++i)
    if (!std::isfinite(pixels[i])) ++non_finite[spec.channelnames[i % spec.nchannels]];
  EXPECT_EQ(non_finite, (std::map<std::string, int>{})) << "non-finite pixels per channel";
  EXPECT_EQ(spec.channelformat(index.at("confidence")), OIIO::TypeDesc::FLOAT);
  EXPECT_EQ(spec.channelformat(index.at("R")), OIIO::TypeDesc::FLOAT);  // 1e5 > 65504
  EXPECT_EQ(spec.channelformat(index.at("G")), OIIO::TypeDesc::HALF);
  const auto at = [&](int u, int v, const std::string& name) {
    return pixels[(static_cast<std::size_t>(v) * spec.width + u) * spec.nchannels + index.at(name)];
  };
  EXPECT_NEAR(at(10, 30, "confidence"), kLargeConfidence, 1e-3 * kLargeConfidence);
  EXPECT_NEAR(at(10, 30, "R"), bright.x(), 1e-3 * bright.x());
}

TEST(ModelExport, FloatExrAndTheViewsFile) {
  Fixture f;
  ExportOptions options = f.Options();
  options.write_ply = options.write_previews = false;
  options.exr_type = ExrPixelType::kFloat;
  options.poses.push_back(Eigen::Isometry3d(Eigen::Translation3d(0.1, 0.0, 0.0)));
  ExportModel(f.model, f.out, options);
  EXPECT_EQ(ReadImageInfo(f.out / "view_001.exr").bits, 32);
  const auto views = ReadTumTrajectory(f.out / "views.txt");
  ASSERT_EQ(views.size(), 2u);
  EXPECT_NEAR(views[1].world_from_camera.translation().x(), 0.1, 1e-9);
  EXPECT_FALSE(fs::exists(f.out / "model.ply"));
  EXPECT_FALSE(fs::exists(f.out / "view_000_saturation.png"));
}

TEST(ModelExport, PreviewsShowFigure4And7Colours) {
  Fixture f;
  ExportModel(f.model, f.out, f.Options());
  const cv::Mat saturation = ReadRgb8(f.out / "view_000_saturation.png");
  const cv::Mat confidence = ReadRgb8(f.out / "view_000_confidence.png");
  const cv::Mat tonemapped = ReadRgb8(f.out / "view_000_exposure.png");
  for (int v = 0; v < 60; ++v)
    for (int u = 0; u < 80; ++u) {
      SCOPED_TRACE(::testing::Message() << "pixel " << u << "," << v);
      const cv::Vec3b s = saturation.at<cv::Vec3b>(v, u), c = confidence.at<cv::Vec3b>(v, u);
      const cv::Vec3b t = tonemapped.at<cv::Vec3b>(v, u);
      if (InValid(u)) {
        EXPECT_TRUE(s[0] == s[1] && s[1] == s[2] && s[0] >= 60) << s;  // grey
        // One confidence: the top of the colour scale, viridis yellow (253, 231, 37).
        EXPECT_GT(c[0], 200);
        EXPECT_GT(c[1], 200);
        EXPECT_LT(c[2], 80);
        // Constant radiance: its luminance Y = 0.2941 is the 99th percentile, so the exposure operator shows
        // sRGB of (0.5, 0.25, 0.125) / Y clipped: (255, 237, 174).
        EXPECT_EQ(t, cv::Vec3b(255, 237, 174));
      } else if (InOver(u)) {
        EXPECT_EQ(s, kPreviewOverexposed);
        EXPECT_EQ(c, kPreviewInvalid);
        EXPECT_EQ(t, cv::Vec3b(255, 255, 255));
      } else if (InUnder(u)) {
        EXPECT_EQ(s, kPreviewUnderexposed);
        EXPECT_EQ(c, kPreviewInvalid);
        EXPECT_EQ(t, cv::Vec3b(0, 0, 0));
      }
    }
}

TEST(ModelExport, PlyKeepsFilteredSurfelsAndLoadsInOpen3d) {
  Fixture f;
  ExportOptions options = f.Options();
  options.write_exr = options.write_previews = false;
  options.filter.min_weight = 10.0f;               // drops the top band
  options.filter.keep_underexposed = false;        // and the right third
  options.filter.box = {{Eigen::Vector3f(-1.0f, -2.0f, 0.0f), Eigen::Vector3f(2.0f, 2.0f, 3.0f)}};  // and x < -1
  const ExportResult result = ExportModel(f.model, f.out, options);
  const SurfelPlyData all = ReadSurfelPly(f.model);
  std::size_t expected = 0;
  for (std::size_t i = 0; i < all.size(); ++i)
    expected += all.weight[i] >= 10.0f && all.color_state[i] != 1 && all.x[i] >= -1.0f;  // 1: under
  ASSERT_GT(expected, 1000u);
  EXPECT_EQ(result.surfels_kept, expected);
  ASSERT_TRUE(result.ply);
  EXPECT_EQ(result.ply->written, expected);
  EXPECT_EQ(result.ply->underexposed, 0u);
  EXPECT_GT(result.ply->valid, 0u);
  EXPECT_GT(result.ply->overexposed, 0u);

  // Both encodings, read by Open3D (python3-open3d): counts, positions and colours against the kept surfels.
  for (const bool ascii : {false, true}) {
    SCOPED_TRACE(ascii ? "ascii" : "binary");
    options.ply_encoding = ascii ? PlyEncoding::kAscii : PlyEncoding::kBinaryLittleEndian;
    options.overwrite = true;
    ExportModel(f.model, f.out, options);
    std::ofstream truth(f.dir / "expected.txt");
    truth << std::setprecision(9);
    for (std::size_t i = 0; i < all.size(); ++i) {
      if (!(all.weight[i] >= 10.0f && all.color_state[i] != 1 && all.x[i] >= -1.0f)) continue;
      // The valid radiance is constant, so its luminance is the 99th percentile: the exposure operator shows
      // sRGB of (0.5, 0.25, 0.125) / Y clipped, Y = 0.2126 x 0.5 + 0.7152 x 0.25 + 0.0722 x 0.125 = 0.2941.
      const bool valid = all.color_state[i] == 0;
      truth << all.x[i] << ' ' << all.y[i] << ' ' << all.z[i] << ' '
            << (valid ? "255 237 174" : "255 255 255") << '\n';
    }
    truth.close();
    const char* python = std::getenv("HDRSLAM_PYTHON3");  // set by CTest: the interpreter with python3-open3d
    const std::string output = RunShell(std::string(python ? python : "python3") + " '" + (testing::SourceDir() / "tests/export/open3d_check.py").string() +
                                   "' '" + (f.out / "model.ply").string() + "' '" + (f.dir / "expected.txt").string() +
                                   "'");
    EXPECT_THAT(output, HasSubstr("open3d_check: ok")) << output;
  }
}

TEST(ModelExport, RefusesExistingOutputsUnlessOverwrite) {
  Fixture f;
  fs::create_directories(f.out);
  testing::WriteText(f.out / "view_000_saturation.png", "not mine");
  const std::string message = testing::ErrorOf([&] { ExportModel(f.model, f.out, f.Options()); });
  EXPECT_THAT(message, HasSubstr((f.out / "view_000_saturation.png").string()));
  EXPECT_THAT(message, HasSubstr("--overwrite"));
  EXPECT_FALSE(fs::exists(f.out / "model.ply"));  // nothing written
  EXPECT_EQ(testing::ReadText(f.out / "view_000_saturation.png"), "not mine");
  ExportOptions options = f.Options();
  options.overwrite = true;
  ExportModel(f.model, f.out, options);
  EXPECT_EQ(ReadRgb8(f.out / "view_000_saturation.png").cols, 80);
}

TEST(ModelExport, AStopRequestEndsTheExportAndLeavesNothing) {
  // The stop flag (SIGINT/SIGTERM in hdrslam-export) is checked between views: the export throws Interrupted and
  // removes its partial directory, as on any error; OUTDIR keeps only what it held.
  Fixture f;
  fs::create_directories(f.out);
  testing::WriteText(f.out / "notes.txt", "mine");
  const std::atomic<bool> stop{true};
  ExportOptions options = f.Options();
  options.stop = &stop;
  EXPECT_THROW(ExportModel(f.model, f.out, options), Interrupted);
  EXPECT_EQ(testing::ListFiles(f.out), std::vector<std::string>{"notes.txt"});
  for (const auto& entry : fs::directory_iterator(f.dir.path()))
    EXPECT_EQ(entry.path().filename().string().find(".partial"), std::string::npos) << entry.path();
}

TEST(ModelExport, OrbitLooksAtTheModelFromEveryView) {
  const SurfelMap map = PlaneModel();
  OrbitOptions orbit;
  orbit.views = 6;
  orbit.up = {0.0, -1.0, 0.0};
  orbit.elevation_deg = 0.0;
  const auto poses = OrbitPoses(map, kIntrinsics, orbit);
  ASSERT_EQ(poses.size(), 6u);
  const Eigen::Vector3d centre(0.0, 0.0, kPlaneZ);
  for (const auto& pose : poses) {
    const Eigen::Vector3d in_camera = pose.inverse() * centre;
    EXPECT_NEAR(in_camera.x(), 0.0, 0.02);  // on the optical axis (the percentile box is centred to a surfel)
    EXPECT_NEAR(in_camera.y(), 0.0, 0.02);
    EXPECT_GT(in_camera.z(), 0.0);
  }
  // The front view (first pose, elevation 0, up -y: on the -(up x x) = -z side) sees the plane's valid third.
  const ModelView view = RenderModelView(map, poses[0], kIntrinsics, {});
  EXPECT_GT(cv::countNonZero(view.state != kEmptyPixel), 80 * 60 / 4);
}

}  // namespace
}  // namespace hdrslam
