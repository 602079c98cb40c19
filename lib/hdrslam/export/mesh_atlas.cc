#include "hdrslam/export/mesh_atlas.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include <Eigen/Eigenvalues>
#include <spdlog/fmt/fmt.h>

#define STBRP_STATIC
#define STB_RECT_PACK_IMPLEMENTATION
#include <stb/stb_rect_pack.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

constexpr EnumName<ChartMethod> kChartMethodNames[] = {{ChartMethod::kNormals, "normals"}, {ChartMethod::kAxes, "axes"}};

// Unit face normal (from the winding) and area; a degenerate triangle takes its vertices' mean normal.
void FaceNormals(const ColouredMesh& mesh, std::vector<Eigen::Vector3f>* normal, std::vector<double>* area) {
  normal->resize(mesh.triangles.size());
  area->resize(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& [a, b, c] = mesh.triangles[t];
    const Eigen::Vector3f cross = (mesh.positions[b] - mesh.positions[a]).cross(mesh.positions[c] - mesh.positions[a]);
    const float norm = cross.norm();
    (*area)[t] = 0.5 * norm;
    Eigen::Vector3f n = norm > 1e-12f ? Eigen::Vector3f(cross / norm) : Eigen::Vector3f::Zero();
    if (norm <= 1e-12f && !mesh.normals.empty()) n = (mesh.normals[a] + mesh.normals[b] + mesh.normals[c]).normalized();
    if (!n.allFinite() || n.squaredNorm() < 0.5f) n = Eigen::Vector3f::UnitZ();
    (*normal)[t] = n;
  }
}

// Triangles sharing an edge: for each triangle, up to three neighbours (-1 none). A non-manifold edge links its
// triangles in sorted order, pairwise.
struct Adjacency {
  std::vector<std::array<int, 3>> neighbour;
  std::vector<std::array<float, 3>> edge_length;  // edge c runs from corner c to corner (c + 1) % 3
};
Adjacency BuildAdjacency(const ColouredMesh& mesh) {
  struct Edge {
    std::uint64_t key;
    int triangle, corner;
  };
  std::vector<Edge> edges;
  edges.reserve(3 * mesh.triangles.size());
  Adjacency adjacency;
  adjacency.neighbour.assign(mesh.triangles.size(), {-1, -1, -1});
  adjacency.edge_length.resize(mesh.triangles.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) {
      const auto u = static_cast<std::uint32_t>(mesh.triangles[t][c]);
      const auto v = static_cast<std::uint32_t>(mesh.triangles[t][(c + 1) % 3]);
      edges.push_back({(static_cast<std::uint64_t>(std::min(u, v)) << 32) | std::max(u, v), static_cast<int>(t), c});
      adjacency.edge_length[t][c] = (mesh.positions[u] - mesh.positions[v]).norm();
    }
  std::sort(edges.begin(), edges.end(), [](const Edge& l, const Edge& r) {
    return l.key != r.key ? l.key < r.key : l.triangle < r.triangle;
  });
  for (std::size_t k = 0; k + 1 < edges.size(); ++k) {
    if (edges[k].key != edges[k + 1].key) continue;
    const Edge &l = edges[k], &r = edges[k + 1];
    if (adjacency.neighbour[l.triangle][l.corner] < 0 && adjacency.neighbour[r.triangle][r.corner] < 0) {
      adjacency.neighbour[l.triangle][l.corner] = r.triangle;
      adjacency.neighbour[r.triangle][r.corner] = l.triangle;
    }
  }
  return adjacency;
}

int DominantAxis(const Eigen::Vector3f& n) {  // 0..5: +x -x +y -y +z -z
  int axis = 0;
  n.cwiseAbs().maxCoeff(&axis);
  return 2 * axis + (n[axis] < 0 ? 1 : 0);
}

// Grows the charts; returns each chart's projection normal.
std::vector<Eigen::Vector3f> GrowCharts(const std::vector<Eigen::Vector3f>& normal, const std::vector<double>& area,
                                        const Adjacency& adjacency, const MeshAtlasOptions& options,
                                        std::vector<std::uint32_t>* chart) {
  const std::size_t n = normal.size();
  constexpr auto kNone = std::numeric_limits<std::uint32_t>::max();
  chart->assign(n, kNone);
  const float min_cos = static_cast<float>(std::cos(options.max_chart_angle_deg * M_PI / 180.0));
  std::vector<Eigen::Vector3f> chart_normal;
  std::deque<int> queue;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if ((*chart)[seed] != kNone) continue;
    const auto id = static_cast<std::uint32_t>(chart_normal.size());
    const int axis = DominantAxis(normal[seed]);
    Eigen::Vector3d sum = area[seed] * normal[seed].cast<double>() + 1e-12 * normal[seed].cast<double>();
    (*chart)[seed] = id;
    queue.assign(1, static_cast<int>(seed));
    while (!queue.empty()) {
      const int t = queue.front();
      queue.pop_front();
      for (int c = 0; c < 3; ++c) {
        const int u = adjacency.neighbour[t][c];
        if (u < 0 || (*chart)[u] != kNone) continue;
        bool join;
        if (options.charts == ChartMethod::kAxes) {
          join = DominantAxis(normal[u]) == axis;
        } else {
          const Eigen::Vector3f mean = sum.normalized().cast<float>();
          join = normal[u].dot(normal[seed]) >= min_cos && normal[u].dot(mean) >= min_cos;
        }
        if (!join) continue;
        (*chart)[u] = id;
        sum += area[u] * normal[u].cast<double>();
        queue.push_back(u);
      }
    }
    if (options.charts == ChartMethod::kAxes) {
      Eigen::Vector3f a = Eigen::Vector3f::Zero();
      a[axis / 2] = axis % 2 ? -1.0f : 1.0f;
      chart_normal.push_back(a);
    } else {
      chart_normal.push_back(sum.normalized().cast<float>());
    }
  }
  return chart_normal;
}

}  // namespace

const char* ToString(ChartMethod method) { return ToName(method, kChartMethodNames); }
ChartMethod ChartMethodFromString(const std::string& name) { return FromName(name, kChartMethodNames, "chart method"); }

bool MeshAtlasOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(MeshAtlasOptions, size, 16, 16384);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(MeshAtlasOptions, max_chart_angle_deg, 0, 44);
  HDRSLAM_CHECK_OPTION_IN(MeshAtlasOptions, gutter_texels, 1, 16);
  return true;
}

std::string MeshAtlas::BriefReport() const {
  return fmt::format("{} charts in {}x{} texels of {:.2f} mm ({:.1f}% covered, {} packing tries); stretch mean {:.3f}, "
                     "max {:.2f}; seams {:.1f} m (+ {:.1f} m of mesh border)",
                     charts, size, size, 1e3 * texel_m, 100.0 * atlas_coverage, pack_attempts, stretch_mean,
                     stretch_max, seam_length_m, border_length_m);
}

nlohmann::json MeshAtlas::ToJson() const {
  return {{"size", size}, {"texel_m", texel_m}, {"charts", charts}, {"coverage", atlas_coverage},
          {"stretch_mean", stretch_mean}, {"stretch_max", stretch_max}, {"seam_length_m", seam_length_m},
          {"border_length_m", border_length_m}, {"pack_attempts", pack_attempts}};
}

MeshAtlas BuildMeshAtlas(const ColouredMesh& mesh, const MeshAtlasOptions& options) {
  options.Check();
  MeshAtlas atlas;
  atlas.size = options.size;
  const std::size_t n = mesh.triangles.size();
  if (n == 0) return atlas;
  HDRSLAM_CHECK(n < static_cast<std::size_t>(std::numeric_limits<int>::max()), "BuildMeshAtlas: too many triangles");
  std::vector<Eigen::Vector3f> normal;
  std::vector<double> area;
  FaceNormals(mesh, &normal, &area);
  const Adjacency adjacency = BuildAdjacency(mesh);
  const std::vector<Eigen::Vector3f> chart_normal = GrowCharts(normal, area, adjacency, options, &atlas.chart);
  atlas.charts = chart_normal.size();
  for (std::size_t t = 0; t < n; ++t)
    for (int c = 0; c < 3; ++c) {
      const int u = adjacency.neighbour[t][c];
      if (u < 0) atlas.border_length_m += adjacency.edge_length[t][c];
      else if (atlas.chart[u] != atlas.chart[t]) atlas.seam_length_m += 0.5 * adjacency.edge_length[t][c];
    }

  // Triangles by chart; each chart's plane basis (the principal axes of its vertices in the plane, so its
  // rectangle is tight) and its (vertex, chart) uv vertices in metres.
  std::vector<std::size_t> chart_begin(atlas.charts + 1, 0);
  for (std::uint32_t c : atlas.chart) ++chart_begin[c + 1];
  for (std::size_t c = 0; c < atlas.charts; ++c) chart_begin[c + 1] += chart_begin[c];
  std::vector<int> by_chart(n);
  {
    std::vector<std::size_t> fill(chart_begin.begin(), chart_begin.end() - 1);
    for (std::size_t t = 0; t < n; ++t) by_chart[fill[atlas.chart[t]]++] = static_cast<int>(t);
  }
  atlas.uv_index.resize(n);
  std::vector<int> uv_of_vertex(mesh.vertex_count(), -1);
  std::vector<std::uint32_t> uv_chart;  // per uv vertex
  std::vector<Eigen::Vector2f> lo(atlas.charts), hi(atlas.charts);
  double stretch_sum = 0.0, area_sum = 0.0;
  for (std::size_t c = 0; c < atlas.charts; ++c) {
    const Eigen::Vector3f nc = chart_normal[c];
    Eigen::Vector3f e1 = nc.unitOrthogonal(), e2 = nc.cross(e1);
    const std::size_t first_uv = atlas.uv_vertices.size();
    for (std::size_t k = chart_begin[c]; k < chart_begin[c + 1]; ++k) {
      const int t = by_chart[k];
      for (int corner = 0; corner < 3; ++corner) {
        const int v = mesh.triangles[t][corner];
        if (uv_of_vertex[v] < 0 || static_cast<std::size_t>(uv_of_vertex[v]) < first_uv) {
          uv_of_vertex[v] = static_cast<int>(atlas.uv_vertices.size());
          atlas.uv_vertices.push_back({mesh.positions[v].dot(e1), mesh.positions[v].dot(e2)});
          uv_chart.push_back(static_cast<std::uint32_t>(c));
        }
        atlas.uv_index[t][corner] = uv_of_vertex[v];
      }
      const double cos_angle = std::max(1e-3f, normal[t].dot(nc));
      stretch_sum += area[t] / cos_angle;
      area_sum += area[t];
      atlas.stretch_max = std::max(atlas.stretch_max, 1.0 / cos_angle);
    }
    // Rotate the chart onto its principal axes.
    const std::size_t count = atlas.uv_vertices.size() - first_uv;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (std::size_t i = first_uv; i < atlas.uv_vertices.size(); ++i) mean += atlas.uv_vertices[i].cast<double>();
    mean /= static_cast<double>(count);
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (std::size_t i = first_uv; i < atlas.uv_vertices.size(); ++i) {
      const Eigen::Vector2d d = atlas.uv_vertices[i].cast<double>() - mean;
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    Eigen::Matrix2f rotation = eig.eigenvectors().transpose().cast<float>();
    if (rotation.determinant() < 0) rotation.row(1) *= -1.0f;  // keep the winding
    if (!rotation.allFinite()) rotation.setIdentity();
    lo[c] = Eigen::Vector2f::Constant(std::numeric_limits<float>::max());
    hi[c] = -lo[c];
    for (std::size_t i = first_uv; i < atlas.uv_vertices.size(); ++i) {
      atlas.uv_vertices[i] = rotation * (atlas.uv_vertices[i] - mean.cast<float>());
      lo[c] = lo[c].cwiseMin(atlas.uv_vertices[i]);
      hi[c] = hi[c].cwiseMax(atlas.uv_vertices[i]);
    }
  }
  atlas.stretch_mean = area_sum > 0 ? stretch_sum / area_sum : 1.0;

  // Pack: texel size from the rectangles' area at ~70% packing efficiency, grown by 5% until all fit.
  double rect_area = 0.0;
  for (std::size_t c = 0; c < atlas.charts; ++c) rect_area += static_cast<double>(hi[c].x() - lo[c].x()) * (hi[c].y() - lo[c].y());
  double texel_m = std::sqrt(std::max(rect_area, 1e-12) / (0.7 * options.size * options.size));
  const int g = options.gutter_texels;
  std::vector<stbrp_rect> rects(atlas.charts);
  std::vector<stbrp_node> nodes(options.size);
  for (;;) {
    ++atlas.pack_attempts;
    bool fits = true;
    for (std::size_t c = 0; c < atlas.charts; ++c) {
      const Eigen::Vector2f extent = (hi[c] - lo[c]) / static_cast<float>(texel_m);
      rects[c].id = static_cast<int>(c);
      rects[c].w = static_cast<int>(std::ceil(extent.x())) + 1 + 2 * g;
      rects[c].h = static_cast<int>(std::ceil(extent.y())) + 1 + 2 * g;
      fits = fits && rects[c].w <= options.size && rects[c].h <= options.size;
    }
    if (fits) {
      stbrp_context context;
      stbrp_init_target(&context, options.size, options.size, nodes.data(), static_cast<int>(nodes.size()));
      if (stbrp_pack_rects(&context, rects.data(), static_cast<int>(rects.size())) == 1) break;
    }
    // Each chart needs at least (1 + 2 gutters)^2 texels however small the texel: past that, no scale helps.
    HDRSLAM_CHECK(atlas.pack_attempts < 200, "the mesh's {} texture charts (each at least {}x{} texels with its "
                  "gutters) do not fit a {}x{} atlas: use a larger --texture", atlas.charts, 2 + 2 * g, 2 + 2 * g,
                  options.size, options.size);
    texel_m *= 1.05;
  }
  atlas.texel_m = texel_m;
  for (std::size_t i = 0; i < atlas.uv_vertices.size(); ++i) {
    const std::uint32_t c = uv_chart[i];
    const Eigen::Vector2f origin(static_cast<float>(rects[c].x + g) + 0.5f, static_cast<float>(rects[c].y + g) + 0.5f);
    atlas.uv_vertices[i] = origin + (atlas.uv_vertices[i] - lo[c]) / static_cast<float>(texel_m);
  }
  double uv_area = 0.0;
  for (std::size_t t = 0; t < n; ++t) {
    const Eigen::Vector2f a = atlas.Uv(t, 0), b = atlas.Uv(t, 1), c = atlas.Uv(t, 2);
    uv_area += 0.5 * std::abs((b - a).x() * (c - a).y() - (b - a).y() * (c - a).x());
  }
  atlas.atlas_coverage = uv_area / (static_cast<double>(options.size) * options.size);
  return atlas;
}

}  // namespace hdrslam
