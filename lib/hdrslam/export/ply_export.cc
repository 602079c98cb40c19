// The exported PLY is written in chunks straight to the temporary file (no second copy of a large model in
// memory); binary records are packed with memcpy, ascii ones with fmt (9 significant digits round-trip floats).
#include "hdrslam/export/ply_export.h"

#include <cmath>
#include <cstring>
#include <fstream>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/progress.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "ply_export.cc writes binary records by memcpy and assumes a little-endian host"
#endif

namespace hdrslam {
namespace {

constexpr std::size_t kRecordBytes = 6 * 4 + 3 + 5 * 4 + 1;  // 48, unpadded
constexpr std::size_t kChunk = 1 << 16;                     // vertices per write

}  // namespace

bool SurfelFilter::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GE(SurfelFilter, min_weight, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GE(SurfelFilter, min_confidence, 0);
  HDRSLAM_CHECK(keep_valid || keep_underexposed || keep_overexposed, "SurfelFilter: no colour state is kept");
  if (box) {
    const auto& [lo, hi] = *box;
    HDRSLAM_CHECK(lo.allFinite() && hi.allFinite() && (lo.array() <= hi.array()).all(),
                  "SurfelFilter.box: need finite corners with min <= max, got ({} {} {}) ({} {} {})", lo.x(), lo.y(),
                  lo.z(), hi.x(), hi.y(), hi.z());
  }
  return true;
}

bool SurfelFilter::Keeps(const SurfelPlyData& data, std::size_t i) const {
  if (data.weight[i] < min_weight || data.color_confidence[i] < min_confidence) return false;
  switch (static_cast<SurfelPlyColourState>(data.color_state[i])) {
    case SurfelPlyColourState::kValid: if (!keep_valid) return false; break;
    case SurfelPlyColourState::kUnderexposed: if (!keep_underexposed) return false; break;
    case SurfelPlyColourState::kOverexposed: if (!keep_overexposed) return false; break;
  }
  if (box) {
    const Eigen::Vector3f p(data.x[i], data.y[i], data.z[i]);
    if (!((p.array() >= (*box)[0].array()).all() && (p.array() <= (*box)[1].array()).all())) return false;
  }
  return true;
}

void FilterSurfels(const SurfelFilter& filter, SurfelPlyData* data) {
  filter.Check();
  std::vector<std::uint8_t> keep(data->size());
  for (std::size_t i = 0; i < data->size(); ++i) keep[i] = filter.Keeps(*data, i);
  data->Compact(keep);
}

bool PlyExportOptions::Check() const { return tonemap.Check(); }

std::string PlyExportResult::BriefReport() const {
  return fmt::format("{} surfels: {} valid colour, {} underexposed, {} overexposed; tonemap {}", written, valid,
                     underexposed, overexposed, tonemap);
}

PlyExportResult WriteExportPly(const std::filesystem::path& path, const SurfelPlyData& data,
                               const PlyExportOptions& options) {
  options.Check();
  TonemapOptions tonemap_options = options.tonemap;
  if (tonemap_options.op == TonemapOperator::kLocal) tonemap_options.op = TonemapOperator::kReinhard;
  PlyExportResult result;
  result.written = data.size();
  std::vector<double> luminance;
  for (std::size_t i = 0; i < data.size(); ++i) {
    switch (static_cast<SurfelPlyColourState>(data.color_state[i])) {
      case SurfelPlyColourState::kValid:
        ++result.valid;
        luminance.push_back(Luminance709(data.radiance_r[i], data.radiance_g[i], data.radiance_b[i]));
        break;
      case SurfelPlyColourState::kUnderexposed: ++result.underexposed; break;
      case SurfelPlyColourState::kOverexposed: ++result.overexposed; break;
    }
  }
  const GlobalTonemap tonemap(luminance, tonemap_options);
  luminance = {};
  result.tonemap = tonemap.Describe();

  const bool ascii = options.encoding == PlyEncoding::kAscii;
  std::string header = fmt::format("ply\nformat {} 1.0\n", ascii ? "ascii" : "binary_little_endian");
  header += "comment hdrslam-export surfel model (docs/formats.md \"Exported PLY\")\n";
  header += "comment red green blue: tonemap " + result.tonemap +
            "; invalid colours white (always overexposed) or black (always underexposed)\n";
  header += "comment radiance_r radiance_g radiance_b: linear radiance, map scale; 0 where invalid\n";
  header += fmt::format("element vertex {}\n", data.size());
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz"}) header += fmt::format("property float {}\n", name);
  for (const char* name : {"red", "green", "blue"}) header += fmt::format("property uchar {}\n", name);
  for (const char* name : {"radius", "radiance_r", "radiance_g", "radiance_b", "color_confidence"})
    header += fmt::format("property float {}\n", name);
  header += "property uchar color_state\nend_header\n";

  Progress progress("ply " + path.filename().string(), data.size(), "surfels");
  WriteFileAtomic(path, [&](const std::filesystem::path& temp) {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    if (!file) ThrowFileError(path, "cannot create the output file");
    file.write(header.data(), static_cast<std::streamsize>(header.size()));
    std::string buffer;
    for (std::size_t begin = 0; begin < data.size(); begin += kChunk) {
      const std::size_t end = std::min(data.size(), begin + kChunk);
      buffer.clear();
      if (!ascii) buffer.resize((end - begin) * kRecordBytes);
      for (std::size_t i = begin; i < end; ++i) {
        cv::Vec3b rgb;
        if (data.color_state[i] == static_cast<std::uint8_t>(SurfelPlyColourState::kValid))
          rgb = tonemap({data.radiance_r[i], data.radiance_g[i], data.radiance_b[i]});
        else
          rgb = data.color_state[i] == static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed)
                    ? cv::Vec3b(255, 255, 255)
                    : cv::Vec3b(0, 0, 0);
        if (ascii) {
          fmt::format_to(std::back_inserter(buffer), "{:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {} {} {} "
                         "{:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {}\n", data.x[i], data.y[i], data.z[i], data.nx[i],
                         data.ny[i], data.nz[i], rgb[0], rgb[1], rgb[2], data.radius[i], data.radiance_r[i],
                         data.radiance_g[i], data.radiance_b[i], data.color_confidence[i], data.color_state[i]);
          continue;
        }
        char* out = buffer.data() + (i - begin) * kRecordBytes;
        const float a[6] = {data.x[i], data.y[i], data.z[i], data.nx[i], data.ny[i], data.nz[i]};
        const float b[5] = {data.radius[i], data.radiance_r[i], data.radiance_g[i], data.radiance_b[i],
                            data.color_confidence[i]};
        std::memcpy(out, a, 24);
        std::memcpy(out + 24, &rgb[0], 3);
        std::memcpy(out + 27, b, 20);
        out[47] = static_cast<char>(data.color_state[i]);
      }
      file.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      progress.Step(end - begin);
    }
    file.close();
    if (!file) ThrowFileError(path, "write error (disk full?)");
  });
  progress.Done();
  return result;
}

}  // namespace hdrslam
