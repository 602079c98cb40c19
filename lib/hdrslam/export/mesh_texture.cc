#include "hdrslam/export/mesh_texture.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr auto kValid = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
constexpr auto kOver = static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed);
constexpr auto kUnder = static_cast<std::uint8_t>(SurfelPlyColourState::kUnderexposed);

float Edge(const Eigen::Vector2f& a, const Eigen::Vector2f& b, const Eigen::Vector2f& p) {
  return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
}

// One pass of dilation: every empty texel with a non-empty 8-neighbour takes its neighbours' colour (the valid
// ones' mean if any is valid). Returns the texels filled.
std::size_t DilateOnce(cv::Mat* radiance, cv::Mat* state, int num_threads) {
  const int size = state->rows;
  const cv::Mat before_state = state->clone(), before_radiance = radiance->clone();
  std::vector<std::size_t> filled(size, 0);
  ParallelFor(0, size, [&](std::size_t row) {
    const int y = static_cast<int>(row);
    for (int x = 0; x < size; ++x) {
      if (before_state.at<std::uint8_t>(y, x) != kEmptyTexel) continue;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      int valid = 0, over = 0, under = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int yy = y + dy, xx = x + dx;
          if (yy < 0 || xx < 0 || yy >= size || xx >= size) continue;
          const std::uint8_t s = before_state.at<std::uint8_t>(yy, xx);
          if (s == kValid) {
            const cv::Vec3f& r = before_radiance.at<cv::Vec3f>(yy, xx);
            sum += Eigen::Vector3f(r[0], r[1], r[2]);
            ++valid;
          }
          over += s == kOver;
          under += s == kUnder;
        }
      if (valid + over + under == 0) continue;
      ++filled[row];
      if (valid > 0) {
        sum /= static_cast<float>(valid);
        radiance->at<cv::Vec3f>(y, x) = {sum.x(), sum.y(), sum.z()};
        state->at<std::uint8_t>(y, x) = kValid;
      } else {
        state->at<std::uint8_t>(y, x) = over > 0 ? kOver : kUnder;
      }
    }
  }, num_threads);
  std::size_t total = 0;
  for (std::size_t f : filled) total += f;
  return total;
}

}  // namespace

bool MeshTextureOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(MeshTextureOptions, dilate_texels, 0, 64);
  return colour.Check();
}

std::string MeshTexture::BriefReport() const {
  return fmt::format("{} texels covered ({} valid, {} underexposed, {} overexposed), {} gutter texels dilated",
                     covered, valid, underexposed, overexposed, dilated);
}

nlohmann::json MeshTexture::ToJson() const {
  return {{"covered_texels", covered}, {"valid_texels", valid}, {"underexposed_texels", underexposed},
          {"overexposed_texels", overexposed}, {"dilated_texels", dilated}};
}

MeshTexture FillMeshTexture(const ColouredMesh& mesh, const MeshAtlas& atlas, const SurfelIndex& surfels,
                            const MeshTextureOptions& options) {
  options.Check();
  const int size = atlas.size;
  MeshTexture texture;
  texture.radiance = cv::Mat(size, size, CV_32FC3, cv::Scalar::all(0));
  texture.state = cv::Mat(size, size, CV_8U, cv::Scalar(kEmptyTexel));
  // Which triangle owns each texel centre (the last one drawn; neighbours on a shared edge agree on the point).
  cv::Mat owner(size, size, CV_32S, cv::Scalar(-1));
  cv::Mat weights(size, size, CV_32FC3, cv::Scalar::all(0));
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector2f a = atlas.Uv(t, 0), b = atlas.Uv(t, 1), c = atlas.Uv(t, 2);
    const float area = Edge(a, b, c);
    if (!(std::abs(area) > 1e-12f)) continue;
    const Eigen::Vector2f lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
    const int x0 = std::max(0, static_cast<int>(std::ceil(lo.x() - 0.5f)));
    const int x1 = std::min(size - 1, static_cast<int>(std::floor(hi.x() - 0.5f)));
    const int y0 = std::max(0, static_cast<int>(std::ceil(lo.y() - 0.5f)));
    const int y1 = std::min(size - 1, static_cast<int>(std::floor(hi.y() - 0.5f)));
    constexpr float kEps = -1e-5f;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2f p(x + 0.5f, y + 0.5f);
        const float w0 = Edge(b, c, p) / area, w1 = Edge(c, a, p) / area, w2 = 1.0f - w0 - w1;
        if (w0 < kEps || w1 < kEps || w2 < kEps) continue;
        owner.at<int>(y, x) = static_cast<int>(t);
        weights.at<cv::Vec3f>(y, x) = {w0, w1, w2};
      }
  }
  ParallelFor(0, size, [&](std::size_t row) {
    const int y = static_cast<int>(row);
    for (int x = 0; x < size; ++x) {
      const int t = owner.at<int>(y, x);
      if (t < 0) continue;
      const cv::Vec3f& w = weights.at<cv::Vec3f>(y, x);
      const auto& [i, j, k] = mesh.triangles[t];
      const Eigen::Vector3f point = w[0] * mesh.positions[i] + w[1] * mesh.positions[j] + w[2] * mesh.positions[k];
      const PointColour colour = ColourAtPoint(surfels, point, options.colour);
      texture.state.at<std::uint8_t>(y, x) = colour.state;
      texture.radiance.at<cv::Vec3f>(y, x) = {colour.radiance.x(), colour.radiance.y(), colour.radiance.z()};
    }
  }, options.num_threads);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const std::uint8_t s = texture.state.at<std::uint8_t>(y, x);
      if (s == kEmptyTexel) continue;
      ++texture.covered;
      texture.valid += s == kValid;
      texture.underexposed += s == kUnder;
      texture.overexposed += s == kOver;
    }
  for (int pass = 0; pass < options.dilate_texels; ++pass)
    texture.dilated += DilateOnce(&texture.radiance, &texture.state, options.num_threads);
  return texture;
}

GlobalTonemap TextureTonemap(const MeshTexture& texture, const TonemapOptions& options) {
  const cv::Mat& state = texture.state;
  std::vector<double> luminance;
  for (int y = 0; y < state.rows; ++y)
    for (int x = 0; x < state.cols; ++x)
      if (state.at<std::uint8_t>(y, x) == kValid) {
        const cv::Vec3f& r = texture.radiance.at<cv::Vec3f>(y, x);
        luminance.push_back(Luminance709(r[0], r[1], r[2]));
      }
  return MeshTonemap(luminance, options);
}

cv::Mat TonemapTexture(const MeshTexture& texture, const GlobalTonemap& tonemap) {
  const cv::Mat& state = texture.state;
  cv::Mat rgb(state.size(), CV_8UC3, cv::Scalar::all(0));
  ParallelFor(0, state.rows, [&](std::size_t row) {
    const int y = static_cast<int>(row);
    for (int x = 0; x < state.cols; ++x) {
      const std::uint8_t s = state.at<std::uint8_t>(y, x);
      if (s == kValid) {
        const cv::Vec3f& r = texture.radiance.at<cv::Vec3f>(y, x);
        rgb.at<cv::Vec3b>(y, x) = tonemap(Eigen::Vector3f(r[0], r[1], r[2]));
      } else if (s == kOver) {
        rgb.at<cv::Vec3b>(y, x) = {255, 255, 255};
      }
    }
  });
  return rgb;
}

std::vector<std::string> TextureExrChannels() { return {"R", "G", "B", "valid"}; }

void WriteTextureExr(const std::filesystem::path& path, const MeshTexture& texture) {
  std::vector<cv::Mat> rgb;
  cv::split(texture.radiance, rgb);
  cv::Mat valid(texture.state.size(), CV_32F);
  for (int y = 0; y < valid.rows; ++y)
    for (int x = 0; x < valid.cols; ++x) valid.at<float>(y, x) = texture.state.at<std::uint8_t>(y, x) == kValid;
  WriteExrChannels(path, {{"R", rgb[0], false}, {"G", rgb[1], false}, {"B", rgb[2], false}, {"valid", valid, false}},
                   {{"hdrslam", "hdrslam-export mesh --texture: linear radiance (the model's scale), valid mask"}});
}

void WriteTexturedObj(const std::filesystem::path& obj_path, const std::filesystem::path& mtl_path,
                      const ColouredMesh& mesh, const MeshAtlas& atlas, const std::string& png_name,
                      const std::vector<std::string>& comments) {
  HDRSLAM_CHECK(atlas.uv_index.size() == mesh.triangles.size(), "WriteTexturedObj: the atlas is of another mesh");
  std::string mtl = "# hdrslam-export mesh --texture: the tonemapped atlas (texture.exr holds the linear radiance)\n"
                    "newmtl hdrslam_texture\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd " + png_name + "\n";
  WriteTextFileAtomic(mtl_path, mtl);
  WriteFileAtomic(obj_path, [&](const std::filesystem::path& temp) {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    if (!file) ThrowFileError(obj_path, "cannot create the output file");
    fmt::memory_buffer out;
    auto flush = [&](bool force) {
      if (!force && out.size() < (1u << 20)) return;
      file.write(out.data(), static_cast<std::streamsize>(out.size()));
      out.clear();
    };
    for (const std::string& comment : comments) fmt::format_to(std::back_inserter(out), "# {}\n", comment);
    fmt::format_to(std::back_inserter(out), "mtllib {}\nusemtl hdrslam_texture\n", mtl_path.filename().string());
    for (const Eigen::Vector3f& p : mesh.positions) {
      fmt::format_to(std::back_inserter(out), "v {:.7g} {:.7g} {:.7g}\n", p.x(), p.y(), p.z());
      flush(false);
    }
    const float inv = 1.0f / static_cast<float>(atlas.size);
    for (const Eigen::Vector2f& uv : atlas.uv_vertices) {
      fmt::format_to(std::back_inserter(out), "vt {:.7g} {:.7g}\n", uv.x() * inv, 1.0f - uv.y() * inv);
      flush(false);
    }
    for (const Eigen::Vector3f& n : mesh.normals) {
      fmt::format_to(std::back_inserter(out), "vn {:.5g} {:.5g} {:.5g}\n", n.x(), n.y(), n.z());
      flush(false);
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      const auto& v = mesh.triangles[t];
      const auto& u = atlas.uv_index[t];
      fmt::format_to(std::back_inserter(out), "f {}/{}/{} {}/{}/{} {}/{}/{}\n", v[0] + 1, u[0] + 1, v[0] + 1,
                     v[1] + 1, u[1] + 1, v[1] + 1, v[2] + 1, u[2] + 1, v[2] + 1);
      flush(false);
    }
    flush(true);
    file.close();
    if (!file) ThrowFileError(obj_path, "write error (disk full?)");
  });
}

}  // namespace hdrslam
