// The only file that includes OpenVDB (its headers are heavy: one translation unit keeps the build short).
#include "hdrslam/export/mesh_surface.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <openvdb/openvdb.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/export/surfel_index.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {

struct SplatGrids {
  openvdb::FloatGrid::Ptr weighted_distance;  // sum of w d
  openvdb::FloatGrid::Ptr weight;             // sum of w
};

// Each disc adds, at the voxel centres within its radius + half a voxel in its plane and within the band along its
// normal, its signed distance d = n . (x - p) with weight w = confidence (1 - (t / R)^2) (t the in-plane distance,
// R the reach), floored at 5% so the rim still counts: fusion's weighted average, per voxel.
SplatGrids Splat(const SurfelPlyData& s, double voxel, double band_m) {
  SplatGrids grids{openvdb::FloatGrid::create(0.0f), openvdb::FloatGrid::create(0.0f)};
  auto sum_acc = grids.weighted_distance->getAccessor();
  auto weight_acc = grids.weight->getAccessor();
  const double inv = 1.0 / voxel;
  Progress progress("mesh: splat", s.size(), "surfels");
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d p(s.x[i], s.y[i], s.z[i]);
    const Eigen::Vector3d n = Eigen::Vector3d(s.nx[i], s.ny[i], s.nz[i]).normalized();
    const double reach = s.radius[i] + 0.5 * voxel;
    const double confidence = std::max(1e-6, static_cast<double>(s.weight[i]));
    // The box of the disc's band: in-plane reach r, along the normal band_m; per axis |n_a| band + sqrt(1 - n_a^2) r.
    Eigen::Vector3i lo, hi;
    for (int a = 0; a < 3; ++a) {
      const double extent = std::abs(n[a]) * band_m + std::sqrt(std::max(0.0, 1.0 - n[a] * n[a])) * reach;
      lo[a] = static_cast<int>(std::ceil((p[a] - extent) * inv));
      hi[a] = static_cast<int>(std::floor((p[a] + extent) * inv));
    }
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Eigen::Vector3d offset = Eigen::Vector3d(x, y, z) * voxel - p;
          const double d = n.dot(offset);
          if (std::abs(d) > band_m) continue;
          const double t2 = (offset - d * n).squaredNorm();
          if (t2 > reach * reach) continue;
          const double w = confidence * std::max(0.05, 1.0 - t2 / (reach * reach));
          const openvdb::Coord c(x, y, z);
          sum_acc.setValue(c, static_cast<float>(sum_acc.getValue(c) + w * d));
          weight_acc.setValue(c, static_cast<float>(weight_acc.getValue(c) + w));
        }
    if ((i & 0xffff) == 0xffff) progress.Step(0x10000);
  }
  progress.Done();
  return grids;
}

// volumeToMesh's vertices sit inside the grid cell whose corners change sign. A corner no disc reached holds the
// background (+band): a sign change against it is the band's edge, not the surface, so such cells are rejected.
bool Supported(const openvdb::FloatGrid::ConstAccessor& weight, const Eigen::Vector3f& position, double inv_voxel,
               double min_weight) {
  const Eigen::Vector3i base = (position.cast<double>() * inv_voxel).array().floor().cast<int>();
  for (int corner = 0; corner < 8; ++corner) {
    const openvdb::Coord c(base.x() + (corner & 1), base.y() + ((corner >> 1) & 1), base.z() + (corner >> 2));
    float w = 0.0f;
    if (!weight.probeValue(c, w) || w < min_weight || !(w > 0.0f)) return false;
  }
  return true;
}

}  // namespace

bool MeshSurfaceOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(MeshSurfaceOptions, voxel_m, 0.0005, 0.5);
  HDRSLAM_CHECK_OPTION_IN(MeshSurfaceOptions, band_voxels, 1.0, 16.0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(MeshSurfaceOptions, min_voxel_weight, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshSurfaceOptions, trim_distance_m, 0);
  return true;
}

std::string MeshSurfaceResult::BriefReport() const {
  return fmt::format("{} surfels -> {} active voxels -> {} triangles; removed {} unsupported, {} trimmed; {} vertices, "
                     "{} triangles, {:.4f} m^2 (splat {:.2f} s, extract {:.2f} s, trim {:.2f} s)",
                     surfels, active_voxels, raw_triangles, unsupported_triangles, trimmed_triangles, vertices,
                     triangles, area_m2, splat_s, extract_s, trim_s);
}

nlohmann::json MeshSurfaceResult::ToJson() const {
  return {{"surfels", surfels},           {"active_voxels", active_voxels},
          {"raw_vertices", raw_vertices}, {"raw_triangles", raw_triangles},
          {"unsupported_triangles", unsupported_triangles}, {"trimmed_triangles", trimmed_triangles},
          {"vertices", vertices}, {"triangles", triangles}, {"area_m2", area_m2},       {"seconds", {{"splat", splat_s}, {"extract", extract_s}, {"trim", trim_s}}}};
}

MeshSurfaceResult MeshSurfels(const SurfelPlyData& surfels, const MeshSurfaceOptions& options) {
  options.Check();
  openvdb::initialize();
  MeshSurfaceResult result;
  result.surfels = surfels.size();
  if (surfels.size() == 0) return result;
  const double voxel = options.voxel_m, band_m = options.band_voxels * voxel;

  Timer timer;
  const SplatGrids grids = Splat(surfels, voxel, band_m);
  openvdb::FloatGrid::Ptr sdf = openvdb::FloatGrid::create(static_cast<float>(band_m));
  sdf->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  {
    auto sdf_acc = sdf->getAccessor();
    const auto sum_acc = grids.weighted_distance->getConstAccessor();
    for (auto it = grids.weight->cbeginValueOn(); it; ++it)
      sdf_acc.setValue(it.getCoord(), sum_acc.getValue(it.getCoord()) / *it);
  }
  result.active_voxels = sdf->activeVoxelCount();
  result.splat_s = timer.ElapsedSeconds();

  timer.Restart();
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*sdf, points, triangles, quads, 0.0, 0.0);
  sdf.reset();
  result.raw_vertices = points.size();
  result.extract_s = timer.ElapsedSeconds();

  timer.Restart();
  std::vector<Eigen::Vector3f> positions(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) positions[i] = {points[i].x(), points[i].y(), points[i].z()};
  points = {};
  // volumeToMesh winds faces counter-clockwise seen from the positive side: the side the surfels' normals face.
  std::vector<std::array<int, 3>> faces;
  faces.reserve(triangles.size() + 2 * quads.size());
  for (const openvdb::Vec3I& t : triangles) faces.push_back({int(t[0]), int(t[1]), int(t[2])});
  for (const openvdb::Vec4I& q : quads) {
    faces.push_back({int(q[0]), int(q[1]), int(q[2])});
    faces.push_back({int(q[0]), int(q[2]), int(q[3])});
  }
  triangles = {};
  quads = {};
  result.raw_triangles = faces.size();

  // Per vertex: supported by the grid (all corners splatted) and within the trim distance of a surfel disc.
  const SurfelIndex index(surfels, std::max(options.trim_distance_m, 0.005));
  const auto weight_acc = grids.weight->getConstAccessor();
  std::vector<std::uint8_t> supported(positions.size()), near(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i)  // the accessor caches, so this loop stays serial
    supported[i] = Supported(weight_acc, positions[i], 1.0 / voxel, options.min_voxel_weight);
  ParallelFor(0, positions.size(), [&](std::size_t i) {
    near[i] = index.AnyDiscWithin(positions[i], options.trim_distance_m);
  });
  std::vector<std::uint8_t> keep_face(faces.size());
  ParallelFor(0, faces.size(), [&](std::size_t f) {
    const auto& [a, b, c] = faces[f];
    if (!supported[a] || !supported[b] || !supported[c]) return;
    const Eigen::Vector3f centroid = (positions[a] + positions[b] + positions[c]) / 3.0f;
    keep_face[f] = near[a] && near[b] && near[c] && index.AnyDiscWithin(centroid, options.trim_distance_m) ? 1 : 2;
  });
  ColouredMesh& mesh = result.mesh;
  std::vector<int> remap(positions.size(), -1);
  for (std::size_t f = 0; f < faces.size(); ++f) {
    if (keep_face[f] != 1) {
      ++(keep_face[f] == 0 ? result.unsupported_triangles : result.trimmed_triangles);
      continue;
    }
    std::array<int, 3> face;
    for (int k = 0; k < 3; ++k) {
      int& target = remap[faces[f][k]];
      if (target < 0) {
        target = static_cast<int>(mesh.positions.size());
        mesh.positions.push_back(positions[faces[f][k]]);
      }
      face[k] = target;
    }
    mesh.triangles.push_back(face);
  }
  // Area-weighted vertex normals (the cross product's length is twice the area).
  std::vector<Eigen::Vector3d> normals(mesh.positions.size(), Eigen::Vector3d::Zero());
  for (const auto& [a, b, c] : mesh.triangles) {
    const Eigen::Vector3d n = (mesh.positions[b] - mesh.positions[a]).cast<double>().cross(
        (mesh.positions[c] - mesh.positions[a]).cast<double>());
    normals[a] += n, normals[b] += n, normals[c] += n;
  }
  const std::size_t n = mesh.positions.size();
  std::vector<Eigen::Vector3f> kept_positions = std::move(mesh.positions);
  mesh.ResizeVertices(n);
  mesh.positions = std::move(kept_positions);
  for (std::size_t i = 0; i < n; ++i)
    mesh.normals[i] = normals[i].norm() > 0 ? Eigen::Vector3f(normals[i].normalized().cast<float>())
                                             : Eigen::Vector3f::UnitZ();
  result.vertices = mesh.vertex_count();
  result.triangles = mesh.triangles.size();
  result.area_m2 = mesh.Area();
  result.trim_s = timer.ElapsedSeconds();
  return result;
}

}  // namespace hdrslam
