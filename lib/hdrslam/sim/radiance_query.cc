#include "hdrslam/sim/radiance_query.h"

#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/text_table.h"
#include "hdrslam/util/atomic_file.h"

namespace hdrslam {

std::vector<Eigen::Vector3d> ReadPointList(const std::filesystem::path& path) {
  const TextTable table = ReadTextTable(path);
  std::vector<Eigen::Vector3d> points;
  points.reserve(table.rows.size());
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 3)
      table.Fail(row, fmt::format("expected 'x y z', found {} field(s)", row.fields.size()));
    points.emplace_back(table.Double(row, 0, "x"), table.Double(row, 1, "y"), table.Double(row, 2, "z"));
  }
  return points;
}

void WriteRadianceQuery(const std::filesystem::path& path, const Scene& scene,
                        const std::vector<Eigen::Vector3d>& points, double tolerance_m) {
  const std::vector<Eigen::Vector3d> radiance = scene.RadianceAt(points, tolerance_m);
  std::string text = fmt::format("# ground-truth radiance (map scale) of scene '{}', tolerance {} m\n# x y z R G B\n",
                                 scene.description().name, tolerance_m);
  for (std::size_t i = 0; i < points.size(); ++i)
    text += fmt::format("{:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}\n", points[i].x(), points[i].y(), points[i].z(),
                        radiance[i].x(), radiance[i].y(), radiance[i].z());
  WriteTextFileAtomic(path, text);
}

}  // namespace hdrslam
