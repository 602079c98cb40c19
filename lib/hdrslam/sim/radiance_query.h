// Ground-truth radiance at 3D points as files, so that evaluation outside this library (or another tool) can
// ask the simulator what a reconstructed surfel should have been (docs/formats.md "Radiance query").
#pragma once

#include <filesystem>
#include <vector>

#include <Eigen/Core>

#include "hdrslam/sim/scene.h"

namespace hdrslam {

// `x y z` per line (metres, world frame), '#' comments; errors name the file and line.
std::vector<Eigen::Vector3d> ReadPointList(const std::filesystem::path& path);
// Writes `x y z R G B` per point (map-scale radiance, nan where no surface lies within tolerance), atomically.
void WriteRadianceQuery(const std::filesystem::path& path, const Scene& scene,
                        const std::vector<Eigen::Vector3d>& points, double tolerance_m);

}  // namespace hdrslam
