#include "hdrslam/export/mesh_render.h"

#include <algorithm>
#include <cmath>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr auto kValid = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
constexpr auto kOver = static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed);
constexpr auto kUnder = static_cast<std::uint8_t>(SurfelPlyColourState::kUnderexposed);

// Bilinear lookup at texel coordinates (x right, y down, texel centres at +0.5) over the valid texels only,
// their weights renormalised; with no valid tap, the state of the nearest non-empty tap (or empty).
std::uint8_t Sample(const MeshTexture& texture, const Eigen::Vector2f& uv, Eigen::Vector3f* radiance) {
  const int size = texture.state.rows;
  const float fx = uv.x() - 0.5f, fy = uv.y() - 0.5f;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const float ax = fx - x0, ay = fy - y0;
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  float weight = 0.0f, best_invalid = -1.0f;
  std::uint8_t invalid_state = kEmptyTexel;
  for (int dy = 0; dy <= 1; ++dy)
    for (int dx = 0; dx <= 1; ++dx) {
      const int x = std::clamp(x0 + dx, 0, size - 1), y = std::clamp(y0 + dy, 0, size - 1);
      const float w = (dx ? ax : 1.0f - ax) * (dy ? ay : 1.0f - ay);
      const std::uint8_t s = texture.state.at<std::uint8_t>(y, x);
      if (s == kValid) {
        const cv::Vec3f& r = texture.radiance.at<cv::Vec3f>(y, x);
        sum += w * Eigen::Vector3f(r[0], r[1], r[2]);
        weight += w;
      } else if (s != kEmptyTexel && w > best_invalid) {
        best_invalid = w, invalid_state = s;
      }
    }
  if (weight > 1e-6f) {
    *radiance = sum / weight;
    return kValid;
  }
  *radiance = Eigen::Vector3f::Zero();
  return invalid_state;
}

}  // namespace

bool MeshRenderOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(MeshRenderOptions, near_m, 0);
  HDRSLAM_CHECK_OPTION_GT(MeshRenderOptions, far_m, near_m);
  return true;
}

MeshRender RenderTexturedMesh(const ColouredMesh& mesh, const MeshAtlas& atlas, const MeshTexture& texture,
                              const Eigen::Isometry3d& world_from_camera, const Intrinsics& k,
                              const MeshRenderOptions& options) {
  options.Check();
  HDRSLAM_CHECK(k.width > 0 && k.height > 0 && k.fx > 0 && k.fy > 0, "RenderTexturedMesh: bad intrinsics");
  HDRSLAM_CHECK(world_from_camera.matrix().allFinite(), "RenderTexturedMesh: the camera pose is not finite");
  HDRSLAM_CHECK(atlas.uv_index.size() == mesh.triangles.size(), "RenderTexturedMesh: the atlas is of another mesh");
  MeshRender render;
  render.world_from_camera = world_from_camera;
  render.radiance = cv::Mat(k.height, k.width, CV_32FC3, cv::Scalar::all(0));
  render.depth = cv::Mat(k.height, k.width, CV_32F, cv::Scalar(0));
  render.state = cv::Mat(k.height, k.width, CV_8U, cv::Scalar(kEmptyTexel));
  // Vertices in the camera frame and on the image (x, y pixels, z metres).
  const Eigen::Isometry3f camera_from_world = world_from_camera.inverse().cast<float>();
  std::vector<Eigen::Vector3f> projected(mesh.vertex_count());
  ParallelFor(0, mesh.vertex_count(), [&](std::size_t v) {
    const Eigen::Vector3f p = camera_from_world * mesh.positions[v];
    projected[v] = p.z() > 0 ? Eigen::Vector3f(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy, p.z())
                             : Eigen::Vector3f(0, 0, p.z());
  }, options.num_threads);
  // Per row band: every triangle overlapping it, a z-buffer in 1/z, then one texture lookup per pixel at the
  // nearest triangle's perspective-correct uv.
  const int bands = std::min(k.height, ConcurrentThreadCount(options.num_threads));
  ParallelFor(0, bands, [&](std::size_t band) {
    const int row0 = static_cast<int>(band * k.height / bands), row1 = static_cast<int>((band + 1) * k.height / bands);
    const int rows = row1 - row0;
    std::vector<float> inv_z(static_cast<std::size_t>(rows) * k.width, 0.0f);
    std::vector<int> winner(inv_z.size(), -1);
    std::vector<Eigen::Vector2f> uv(inv_z.size());
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& [i, j, l] = mesh.triangles[t];
      const Eigen::Vector3f &a = projected[i], &b = projected[j], &c = projected[l];
      if (a.z() < options.near_m || b.z() < options.near_m || c.z() < options.near_m) continue;
      if (a.z() > options.far_m && b.z() > options.far_m && c.z() > options.far_m) continue;
      const float ymin = std::min({a.y(), b.y(), c.y()}), ymax = std::max({a.y(), b.y(), c.y()});
      const int y0 = std::max(row0, static_cast<int>(std::ceil(ymin))), y1 = std::min(row1 - 1, static_cast<int>(std::floor(ymax)));
      if (y0 > y1) continue;
      const float xmin = std::min({a.x(), b.x(), c.x()}), xmax = std::max({a.x(), b.x(), c.x()});
      const int x0 = std::max(0, static_cast<int>(std::ceil(xmin))), x1 = std::min(k.width - 1, static_cast<int>(std::floor(xmax)));
      if (x0 > x1) continue;
      const float area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
      if (!(std::abs(area) > 1e-9f)) continue;
      const float inv_area = 1.0f / area;
      const Eigen::Vector3f w_z(1.0f / a.z(), 1.0f / b.z(), 1.0f / c.z());
      const Eigen::Vector2f ua = atlas.Uv(t, 0), ub = atlas.Uv(t, 1), uc = atlas.Uv(t, 2);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          // Screen-space barycentrics (both windings: back faces are drawn too; the z-buffer decides).
          const float w0 = ((b.x() - x) * (c.y() - y) - (b.y() - y) * (c.x() - x)) * inv_area;
          const float w1 = ((c.x() - x) * (a.y() - y) - (c.y() - y) * (a.x() - x)) * inv_area;
          const float w2 = 1.0f - w0 - w1;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          const float iz = w0 * w_z[0] + w1 * w_z[1] + w2 * w_z[2];  // 1/z is affine on the screen
          const std::size_t p = static_cast<std::size_t>(y - row0) * k.width + x;
          if (iz <= inv_z[p]) continue;
          inv_z[p] = iz;
          winner[p] = static_cast<int>(t);
          // Perspective-correct: uv / z is affine on the screen.
          uv[p] = (w0 * w_z[0] * ua + w1 * w_z[1] * ub + w2 * w_z[2] * uc) / iz;
        }
    }
    for (int y = row0; y < row1; ++y)
      for (int x = 0; x < k.width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y - row0) * k.width + x;
        if (winner[p] < 0) continue;
        Eigen::Vector3f radiance;
        const std::uint8_t s = Sample(texture, uv[p], &radiance);
        render.state.at<std::uint8_t>(y, x) = s == kEmptyTexel ? kUnder : s;  // a seen triangle is never empty
        render.radiance.at<cv::Vec3f>(y, x) = {radiance.x(), radiance.y(), radiance.z()};
        render.depth.at<float>(y, x) = 1.0f / inv_z[p];
      }
  }, options.num_threads);
  return render;
}

void WriteMeshRender(const std::filesystem::path& exr_path, const std::filesystem::path& png_path,
                     const MeshRender& render, const GlobalTonemap& tonemap) {
  std::vector<cv::Mat> rgb;
  cv::split(render.radiance, rgb);
  cv::Mat valid(render.state.size(), CV_32F);
  cv::Mat png(render.state.size(), CV_8UC3, cv::Scalar::all(0));
  for (int y = 0; y < valid.rows; ++y)
    for (int x = 0; x < valid.cols; ++x) {
      const std::uint8_t s = render.state.at<std::uint8_t>(y, x);
      valid.at<float>(y, x) = s == kValid;
      if (s == kValid) {
        const cv::Vec3f& r = render.radiance.at<cv::Vec3f>(y, x);
        png.at<cv::Vec3b>(y, x) = tonemap(Eigen::Vector3f(r[0], r[1], r[2]));
      } else if (s == kOver) {
        png.at<cv::Vec3b>(y, x) = {255, 255, 255};
      }
    }
  const Eigen::Quaterniond q(render.world_from_camera.rotation());
  const Eigen::Vector3d t = render.world_from_camera.translation();
  const std::string pose = fmt::format("{:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}", t.x(), t.y(), t.z(), q.x(),
                                       q.y(), q.z(), q.w());
  WriteExrChannels(exr_path, {{"R", rgb[0], false}, {"G", rgb[1], false}, {"B", rgb[2], false},
                              {"Z", render.depth, false}, {"valid", valid, false}},
                   {{"world_from_camera_tum", pose}});
  WriteImage(png_path, png);
}

}  // namespace hdrslam
