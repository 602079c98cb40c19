// Writes the fuzz targets' seed corpus (tests/fuzz/corpus/<target>/) with the library's own writers, plus
// hand-built files in the imported formats (radical's binary cv::Mat, TUM's pcalib.txt) the library only reads.
// Small on purpose: 8x6 images, a tetrahedron, a few lines per index. Usage: hdrslam_fuzz_seeds OUTDIR
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include <opencv2/core.hpp>

#include "fuzz_support.h"
#include "hdrslam/geometry/rigid.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/klg.h"
#include "hdrslam/io/mesh_ply.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/calibration_files.h"
#include "hdrslam/sim/scene.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

constexpr int kWidth = 8, kHeight = 6;

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A multi-file seed: the files' contents with separator lines between them.
std::string Sections(const std::vector<fs::path>& files) {
  std::string out;
  for (std::size_t i = 0; i < files.size(); ++i) {
    if (i > 0) out += std::string(fuzz::kSectionSeparator) + "\n";
    out += ReadBytes(files[i]);
  }
  return out;
}

// radical's cv::Mat serialisation: magic, type, dims, rows, cols (uint32 little-endian), then the elements.
std::string RadicalMat(const cv::Mat& mat) {
  std::string out;
  auto put = [&out](std::uint32_t v) {
    for (int b = 0; b < 4; ++b) out += static_cast<char>((v >> (8 * b)) & 0xFF);
  };
  put(0xC4A1FDD9u);
  put(static_cast<std::uint32_t>(mat.type()));
  put(2);
  put(static_cast<std::uint32_t>(mat.rows));
  put(static_cast<std::uint32_t>(mat.cols));
  out.append(reinterpret_cast<const char*>(mat.data), mat.total() * mat.elemSize());
  return out;
}

// 1 at the centre, falling to about 0.6 at the corners.
cv::Mat RadialFalloff() {
  cv::Mat map(kHeight, kWidth, CV_32FC3);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const double dx = (x - 3.5) / 4.0, dy = (y - 2.5) / 4.0;
      const float v = static_cast<float>(1.0 - 0.25 * (dx * dx + dy * dy));
      map.at<cv::Vec3f>(y, x) = cv::Vec3f(v, v * 0.98f, v * 0.96f);
    }
  return VignettingMap::NormalizeToUnitMax(map);
}

std::vector<StampedPose> Poses(int count, double t0) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < count; ++i) {
    StampedPose pose;
    pose.timestamp = t0 + 0.033 * i;
    pose.world_from_camera.linear() = Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pose.world_from_camera.translation() = Eigen::Vector3d(0.01 * i, -0.02 * i, 0.5);
    poses.push_back(pose);
  }
  return poses;
}

void Crf(const fs::path& dir) {
  const InverseResponse srgb = InverseResponse::Srgb();
  WriteInverseResponse(dir / "srgb.txt", srgb, {"seed: the sRGB curve"});
  std::string rows, pcalib;
  for (int c = 0; c < 3; ++c)
    for (int level = 0; level < 256; ++level)
      rows += fmt::format("{:.6g}{}", srgb.channel(c)[level], level < 255 ? ' ' : '\n');
  fuzz::WriteFile(dir / "no_valid_range.txt", "# three rows, no valid_range line\n" + rows);
  for (int level = 0; level < 256; ++level) pcalib += fmt::format("{:.6g}{}", 255.0 * std::pow(level / 255.0, 2.2), level < 255 ? ' ' : '\n');
  fuzz::WriteFile(dir / "pcalib.txt", pcalib);
  cv::Mat bgr(1, 256, CV_32FC3);
  for (int level = 0; level < 256; ++level)
    bgr.at<cv::Vec3f>(0, level) = cv::Vec3f(static_cast<float>(srgb.channel(2)[level]),
                                            static_cast<float>(srgb.channel(1)[level]),
                                            static_cast<float>(srgb.channel(0)[level]));
  fuzz::WriteFile(dir / "radical.crf", RadicalMat(bgr));
}

void Vignetting(const fs::path& dir) {
  const cv::Mat rgb = RadialFalloff();
  WriteVignetting(dir / "map.exr", VignettingMap(rgb));
  std::vector<cv::Mat> planes;
  cv::split(rgb, planes);
  cv::Mat grey16, grey8;
  planes[0].convertTo(grey16, CV_16U, 65535.0);
  planes[0].convertTo(grey8, CV_8U, 255.0);
  WriteImage(dir / "vignette16.png", grey16);
  WriteImage(dir / "vignette8.png", grey8);
  cv::Mat bgr;
  cv::merge(std::vector<cv::Mat>{planes[2], planes[1], planes[0]}, bgr);
  fuzz::WriteFile(dir / "nonparametric.vgn", "NonparametricVignettingModel\n" + RadicalMat(bgr));
  cv::Mat coefficients(5, 1, CV_64FC3);  // [cx cy b1 b2 b3] per channel, BGR
  const double k[5] = {3.5, 2.5, -0.01, 0.0001, 0.0};
  for (int i = 0; i < 5; ++i) coefficients.at<cv::Vec3d>(i, 0) = cv::Vec3d(k[i], k[i], k[i]);
  fuzz::WriteFile(dir / "polynomial.vgn", "PolynomialVignettingModel 3 8 6\n" + RadicalMat(coefficients));
}

void CameraYaml(const fs::path& dir) {
  WriteCameraYaml(dir / "fr1.yaml", TumCameraPreset("fr1"));
  CameraInfo camera = TumCameraPreset("fr3");
  camera.width = kWidth;
  camera.height = kHeight;
  camera.crf = dir / "response.txt";
  camera.vignetting = dir / "vignetting.exr";
  WriteCameraYaml(dir / "calibrated.yaml", camera);
  fuzz::WriteFile(dir / "plain.yaml", "width: 8\nheight: 6\nfx: 6.5\nfy: 6.5\ncx: 3.5\ncy: 2.5\ndepth_scale: 1000\n");
}

void SequenceSeeds(const fs::path& dir, const fs::path& work) {
  std::vector<TimedPath> rgb, depth;
  std::vector<ExposureRecord> exposures;
  for (int i = 1; i <= 3; ++i) {
    rgb.push_back({1.0 + 0.033 * i, work / fmt::format("rgb/{}.png", i), 0});
    depth.push_back({1.0 + 0.033 * i + 0.004, work / fmt::format("depth/{}.png", i), 0});
    exposures.push_back({1.0 + 0.033 * i, 5.0 * i, i == 3 ? 2.0 : 1.0});
  }
  WriteTimedPathIndex(work / "rgb.txt", rgb, "seed");
  WriteTimedPathIndex(work / "depth.txt", depth, "seed");
  WriteExposureIndex(work / "exposure.txt", exposures);
  WriteTumTrajectory(work / "groundtruth.txt", Poses(4, 1.0));
  fuzz::WriteFile(dir / "tum.txt", Sections({work / "rgb.txt", work / "depth.txt"}));
  fuzz::WriteFile(dir / "exposures.txt", Sections({work / "rgb.txt", work / "depth.txt", work / "exposure.txt"}));
  fuzz::WriteFile(dir / "full.txt", Sections({work / "rgb.txt", work / "depth.txt", work / "exposure.txt",
                                              work / "groundtruth.txt"}));
}

void Bracketed(const fs::path& dir, const fs::path& work) {
  // No library writer for brackets.txt outside the simulator (sim/simulated_outputs.cc); the layout of
  // docs/formats.md: `timestamp exposure_ms path`, the shots of a frame on consecutive lines.
  fuzz::WriteFile(work / "brackets.txt",
                  "# timestamp exposure_ms path\n1.000000 2.5 rgb/1.png\n1.000000 10 rgb/2.png\n1.000000 40 rgb/3.png\n"
                  "1.100000 10 rgb/2.png\n1.100000 2.5 rgb/1.png\n");
  fuzz::WriteFile(dir / "brackets.txt", Sections({work / "brackets.txt", work / "depth.txt"}));
  fuzz::WriteFile(dir / "brackets_gt.txt",
                  Sections({work / "brackets.txt", work / "depth.txt", work / "groundtruth.txt"}));
}

void ExposureList(const fs::path& dir, const fs::path& work) {
  WriteExposureList(work / "stack.txt", {{work / "rgb/1.png", 2.5, 0}, {work / "rgb/2.png", 10.0, 0},
                                         {work / "rgb/3.png", 40.0, 0}});
  fuzz::WriteFile(dir / "stack.txt", ReadBytes(work / "stack.txt"));
}

// hdrslam-export mesh's mesh.ply (docs/formats.md "Mesh PLY"): the tetrahedron with a valid, an underexposed and
// an overexposed vertex.
void MeshPly(const fs::path& dir) {
  ColouredMesh mesh;
  for (const Eigen::Vector3d& v : fuzz::TetrahedronMesh().vertices) mesh.positions.push_back(v.cast<float>());
  mesh.triangles = fuzz::TetrahedronMesh().triangles;
  mesh.ResizeVertices(mesh.positions.size());
  for (std::size_t i = 0; i < mesh.vertex_count(); ++i) {
    mesh.normals[i] = mesh.positions[i].normalized();
    if (!mesh.normals[i].allFinite()) mesh.normals[i] = Eigen::Vector3f::UnitZ();
    mesh.color_state[i] = static_cast<std::uint8_t>(i % 3);
    if (i % 3 == 0) mesh.radiance[i] = {0.5f, 0.25f, 0.125f}, mesh.rgb[i] = {200, 100, 50}, mesh.color_confidence[i] = 4;
  }
  mesh.comments = {"seed"};
  WriteColouredMeshPly(dir / "tetra.ply", mesh);
}

void Ply(const fs::path& dir) {
  WritePlyMesh(dir / "tetra_binary.ply", fuzz::TetrahedronMesh(), PlyEncoding::kBinaryLittleEndian);
  WritePlyMesh(dir / "tetra_ascii.ply", fuzz::TetrahedronMesh(), PlyEncoding::kAscii);
  // The other layouts the reader accepts: double coordinates with extra properties, ushort counts, a quad,
  // `vertex_index`, an element it skips.
  fuzz::WriteFile(dir / "quad_ascii.ply",
                  "ply\nformat ascii 1.0\ncomment seed\nelement vertex 4\nproperty double x\nproperty double y\n"
                  "property double z\nproperty float nx\nproperty uchar red\nelement face 1\n"
                  "property list ushort uint vertex_index\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
                  "end_header\n0 0 0 0 255\n1 0 0 0 255\n1 1 0 0 255\n0 1 0 0 255\n4 0 1 2 3\n0 1\n");
}

void SceneSeeds(const fs::path& dir) {
  WriteSceneYaml(dir / "cavity.yaml", BuiltinScene("cavity"));
  SceneDescription scene;
  scene.name = "seed";
  Shape mesh;
  mesh.name = "tetra";
  mesh.kind = ShapeKind::kMesh;
  mesh.mesh = "mesh.ply";  // the fixture's, beside the scene file
  mesh.mesh_scale = 0.5;
  mesh.material.texture.kind = TextureKind::kChecker;
  Shape sphere;
  sphere.name = "ball";
  sphere.kind = ShapeKind::kSphere;
  sphere.world_from_object = PoseFromEulerDeg({1, 0, 0}, {10, 20, 30});
  Shape plane;
  plane.name = "floor";
  plane.kind = ShapeKind::kPlane;
  plane.size = {4, 4, 0};
  scene.shapes = {mesh, sphere, plane};
  scene.point_lights.push_back({{0, 0, 2}, {1, 1, 1}});
  AreaLight window;
  window.name = "window";
  window.world_from_light = PoseFromEulerDeg({0, 2, 1}, {90, 0, 0});
  window.samples = 4;
  scene.area_lights.push_back(window);
  WriteSceneYaml(dir / "mesh_lights.yaml", scene);
}

void Klg(const fs::path& dir) {
  cv::Mat rgb(kHeight, kWidth, CV_8UC3), depth(kHeight, kWidth, CV_16U);
  cv::randu(rgb, 0, 255);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) depth.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(800 + 10 * x + y);
  struct Variant {
    const char* name;
    bool compress;
    KlgImageEncoding image;
  };
  for (const Variant& v : {Variant{"jpeg_zlib.klg", true, KlgImageEncoding::kJpeg},
                           Variant{"raw_raw.klg", false, KlgImageEncoding::kRaw},
                           Variant{"depth_only.klg", true, KlgImageEncoding::kNone}}) {
    KlgWriterOptions options;
    options.format.width = kWidth;
    options.format.height = kHeight;
    options.compress_depth = v.compress;
    options.image = v.image;
    KlgWriter writer(dir / v.name, options);
    writer.Write(1.0, rgb, depth);
    writer.Write(1.033, rgb, depth);
    writer.Close();
  }
}

}  // namespace
}  // namespace hdrslam

int main(int argc, char** argv) {
  using namespace hdrslam;
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUTDIR   (e.g. tests/fuzz/corpus)\n", argv[0]);
    return 2;
  }
  try {
    const fs::path out = fs::absolute(argv[1]);  // camera.yaml paths are written relative to the yaml
    const fs::path work = fuzz::Scratch::Dir() / "seeds";
    for (const std::string& name : fuzz::FixtureImages()) fuzz::WriteFile(work / name, "");
    for (const char* target : {"crf", "vignetting", "camera_yaml", "trajectory", "sequence", "bracketed",
                               "exposure_list", "ply", "mesh_ply", "scene", "klg"})
      fs::create_directories(out / target);
    Crf(out / "crf");
    Vignetting(out / "vignetting");
    CameraYaml(out / "camera_yaml");
    WriteTumTrajectory(out / "trajectory" / "poses.txt", Poses(5, 1305031102.175304));
    SequenceSeeds(out / "sequence", work);
    Bracketed(out / "bracketed", work);
    ExposureList(out / "exposure_list", work);
    Ply(out / "ply");
    MeshPly(out / "mesh_ply");
    SceneSeeds(out / "scene");
    Klg(out / "klg");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
