// PLY meshes: ascii and binary round trips, the variants other tools write, and errors naming file and line.
#include "hdrslam/io/ply.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "support/test_support.h"

namespace hdrslam {
namespace {

using ::testing::HasSubstr;
using testing::ErrorOf;
using testing::Loc;
using testing::TempDir;
using testing::WriteText;

PlyMesh RandomMesh(int num_vertices, int num_triangles, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coordinate(-10.0f, 10.0f);
  std::uniform_int_distribution<int> index(0, num_vertices - 1);
  PlyMesh mesh;
  for (int i = 0; i < num_vertices; ++i) mesh.vertices.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
  for (int i = 0; i < num_triangles; ++i) mesh.triangles.push_back({index(rng), index(rng), index(rng)});
  return mesh;
}

void ExpectEqual(const PlyMesh& a, const PlyMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  for (std::size_t i = 0; i < a.vertices.size(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]) << i;
  for (std::size_t i = 0; i < a.triangles.size(); ++i) EXPECT_EQ(a.triangles[i], b.triangles[i]) << i;
}

TEST(Ply, AsciiAndBinaryRoundTripsAreExact) {
  TempDir dir;
  const PlyMesh mesh = RandomMesh(200, 300, 3);  // float-representable coordinates
  WritePlyMesh(dir / "a.ply", mesh, PlyEncoding::kAscii);
  WritePlyMesh(dir / "b.ply", mesh, PlyEncoding::kBinaryLittleEndian);
  ExpectEqual(ReadPlyMesh(dir / "a.ply"), mesh);
  ExpectEqual(ReadPlyMesh(dir / "b.ply"), mesh);
  EXPECT_THAT(testing::ReadText(dir / "a.ply"), HasSubstr("format ascii 1.0"));
  EXPECT_THAT(testing::ReadText(dir / "b.ply"), HasSubstr("format binary_little_endian 1.0"));
}

TEST(Ply, ReadsPolygonsDoublesExtraPropertiesAndOtherElements) {
  TempDir dir;
  WriteText(dir / "quad.ply",
            "ply\r\nformat ascii 1.0\ncomment a quad and a pentagon\nelement vertex 6\nproperty double x\n"
            "property double y\nproperty double z\nproperty uchar red\nelement face 2\n"
            "property list uint int vertex_index\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
            "end_header\n0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0.5 7\n\n0.25 0.125 3 1\n0.1 0.2 0.3 4\n"
            "4 0 1 2 3\n5 0 1 2 3 4\n0 1\n");
  const PlyMesh mesh = ReadPlyMesh(dir / "quad.ply");
  ASSERT_EQ(mesh.vertices.size(), 6u);
  EXPECT_EQ(mesh.vertices[3], Eigen::Vector3d(0, 1, 0.5));
  EXPECT_EQ(mesh.vertices[4], Eigen::Vector3d(0.25, 0.125, 3));
  // Fans: 2 + 3 triangles, all around vertex 0.
  ASSERT_EQ(mesh.triangles.size(), 5u);
  EXPECT_EQ(mesh.triangles[1], (std::array<int, 3>{0, 2, 3}));
  EXPECT_EQ(mesh.triangles[4], (std::array<int, 3>{0, 3, 4}));
}

TEST(Ply, ReadsBinaryWithDoubleCoordinatesAndUintLists) {
  TempDir dir;
  std::string data =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
      "property double z\nproperty float confidence\nelement face 1\nproperty list int uint vertex_indices\nend_header\n";
  auto put = [&data](auto value) { data.append(reinterpret_cast<const char*>(&value), sizeof(value)); };
  const double coords[3][3] = {{0.1, 0.2, 0.3}, {1.5, -2.25, 1e-3}, {7, 8, 9}};
  for (const auto& v : coords) {
    for (double c : v) put(c);
    put(0.5f);
  }
  put(std::int32_t{3});
  for (std::uint32_t i : {2u, 1u, 0u}) put(i);
  WriteText(dir / "b.ply", data);
  const PlyMesh mesh = ReadPlyMesh(dir / "b.ply");
  ASSERT_EQ(mesh.vertices.size(), 3u);
  EXPECT_EQ(mesh.vertices[1], Eigen::Vector3d(1.5, -2.25, 1e-3));
  ASSERT_EQ(mesh.triangles.size(), 1u);
  EXPECT_EQ(mesh.triangles[0], (std::array<int, 3>{2, 1, 0}));

  WriteText(dir / "truncated.ply", data.substr(0, data.size() - 3));
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(dir / "truncated.ply"); }),
              ::testing::AllOf(HasSubstr("truncated.ply"), HasSubstr("truncated")));
}

TEST(Ply, ErrorsNameTheFileAndTheLine) {
  TempDir dir;
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const auto file = dir / "bad.ply";
  WriteText(file, header + "0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 11) + " 'x' is not a number"));
  WriteText(file, header + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 13)));
  WriteText(file, header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("vertex 5"));
  WriteText(file, header + "0 0 0\n1 0 0 4\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 11)));
  WriteText(file, header + "0 0 0\n1 0 0\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("unexpected end of file"));
  WriteText(file, header + "0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("not finite"));
  WriteText(file, "ply\nformat binary_big_endian 1.0\nend_header\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 2) + " unsupported PLY format"));
  WriteText(file, "solid stl\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 1) + " not a PLY file"));
  WriteText(file, "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("end_header"));
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(dir / "absent.ply"); }), HasSubstr("absent.ply"));
  PlyMesh bad;
  bad.vertices.emplace_back(0, 0, 0);
  bad.triangles.push_back({0, 0, 1});
  EXPECT_THAT(ErrorOf([&] { WritePlyMesh(dir / "out.ply", bad); }), HasSubstr("out of range"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out.ply"));
}

// Found by fuzzing (tests/fuzz/regression/ply/): sizes and indices that do not fit are errors, never a huge
// allocation, a loop over nothing, or an out-of-range conversion.
TEST(Ply, ImplausibleCountsAndIndicesAreErrors) {
  TempDir dir;
  const auto file = dir / "bad.ply";
  const std::string binary = "ply\nformat binary_little_endian 1.0\n";
  WriteText(file, binary + "element vertex 4000000000000\nproperty float x\nproperty float y\nproperty float z\n"
                           "end_header\n" + std::string(24, '\0'));
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }),
              HasSubstr("element 'vertex' declares 4000000000000 instances, more than the 24 bytes"));
  WriteText(file, binary + "element junk 4000000000000000\nelement vertex 0\nproperty float x\nproperty float y\n"
                           "property float z\nend_header\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("element 'junk' has 4000000000000000 instances but no"));
  std::string data = binary + "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                              "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  data += std::string(36, '\0');
  data += '\3';
  for (std::uint32_t index : {0u, 1u, 4000000000u}) data.append(reinterpret_cast<const char*>(&index), 4);
  WriteText(file, data);
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr("face 0 has a vertex index 4000000000 beyond the int"));
  const std::string ascii = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                            "0 0 0\n1 0 0\n0 1 0\n";
  WriteText(file, ascii + "3 0 1 1e300\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 13) + " '1e300' is out of range"));
  WriteText(file, ascii + "300 0 1 2\n");
  EXPECT_THAT(ErrorOf([&] { ReadPlyMesh(file); }), HasSubstr(Loc(file, 13) + " '300' is out of range"));
}

}  // namespace
}  // namespace hdrslam
