// Surfel PLY: fixed 64-byte little-endian records behind a header that is written, and checked on reading,
// line by line; the colour fields decode the 64-bit HDR colour (hdr_colour.h) into plain units.
#include "hdrslam/slam/surfel_ply.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "hdrslam/io/ply.h"
#include "hdrslam/radiometry/display.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/soa.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "surfel_ply.cc writes records by memcpy and assumes a little-endian host"
#endif

namespace hdrslam {
namespace {

// One vertex: x..weight 32 bytes, confidence 4, radiance 12, red green blue color_state 4, exposures 8,
// last_seen 4.
constexpr std::size_t kRecordBytes = 64;

// Preview colours of invalid surfels: what the camera saw.
constexpr std::uint8_t kOverPreview = 255, kUnderPreview = 0;

// A surfel farther from the origin than this on some axis is a corrupt or foreign file, not a room or a
// building: the renderer's depth range and float precision (0.06 m steps at 1e6 m) end long before.
constexpr float kMaxCoordinateM = 1e6f;
// How far a normal's length may be from 1: the writer's are unit to float precision.
constexpr float kNormalLengthTolerance = 0.01f;

// The first thing that makes a finite vertex unusable (every render of it came out empty), or "".
// a: x y z nx ny nz radius (the record's first floats).
std::string VertexProblem(const float* a) {
  for (int k = 0; k < 3; ++k)
    if (std::abs(a[k]) > kMaxCoordinateM)
      return fmt::format("{} = {} m is beyond {:.0f} m from the origin", "xyz"[k], a[k], kMaxCoordinateM);
  const float length = std::sqrt(a[3] * a[3] + a[4] * a[4] + a[5] * a[5]);
  if (length == 0.0f) return "zero normal";
  if (std::abs(length - 1.0f) > kNormalLengthTolerance)
    return fmt::format("normal ({}, {}, {}) has length {}, expected a unit vector", a[3], a[4], a[5], length);
  if (!(a[6] > 0.0f)) return fmt::format("radius {} must be > 0", a[6]);
  return {};
}

}  // namespace

void SurfelPlyData::Resize(std::size_t n) {
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight, &color_confidence, &radiance_r, &radiance_g,
                  &radiance_b, &exposure_min_ms, &exposure_max_ms})
    v->resize(n);
  for (auto* v : {&red, &green, &blue, &color_state}) v->resize(n);
  last_seen.resize(n);
}

void SurfelPlyData::Compact(const std::vector<std::uint8_t>& keep) {
  HDRSLAM_CHECK(keep.size() == size(), "SurfelPlyData::Compact: {} flags for {} vertices", keep.size(), size());
  for (auto* v : {&x, &y, &z, &nx, &ny, &nz, &radius, &weight, &color_confidence, &radiance_r, &radiance_g,
                  &radiance_b, &exposure_min_ms, &exposure_max_ms})
    CompactArray(keep, v);
  for (auto* v : {&red, &green, &blue, &color_state}) CompactArray(keep, v);
  CompactArray(keep, &last_seen);
}

bool SurfelPlyOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GE(SurfelPlyOptions, min_weight, 0);
  HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(SurfelPlyOptions, preview_percentile, 0, 100);
  return true;
}

std::string SurfelPlyWriteResult::BriefReport() const {
  return fmt::format("{} surfels: {} valid colour ({:.1f}%), {} underexposed, {} overexposed; preview scale {:.4g}",
                     written, valid, 100.0 * valid_fraction(), underexposed, overexposed, preview_scale);
}

std::vector<std::string> SurfelPlyPropertyLines(std::size_t vertex_count) {
  std::vector<std::string> lines = {fmt::format("element vertex {}", vertex_count)};
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz", "radius", "weight", "color_confidence", "radiance_r",
                           "radiance_g", "radiance_b"})
    lines.push_back(fmt::format("property float {}", name));
  for (const char* name : {"red", "green", "blue", "color_state"}) lines.push_back(fmt::format("property uchar {}", name));
  lines.push_back("property float exposure_min_ms");
  lines.push_back("property float exposure_max_ms");
  lines.push_back("property uint32 last_seen");
  return lines;
}

SurfelPlyData ToSurfelPlyData(const SurfelMap& map, const SurfelPlyOptions& options, SurfelPlyWriteResult* result) {
  options.Check();
  const std::size_t n = map.size();
  HDRSLAM_CHECK(map.y.size() == n && map.z.size() == n && map.nx.size() == n && map.ny.size() == n &&
                    map.nz.size() == n && map.radius.size() == n && map.weight.size() == n &&
                    map.colour.size() == n && map.last_seen.size() == n,
                "ToSurfelPlyData: the surfel map's arrays differ in size");
  std::vector<std::size_t> selected;
  selected.reserve(map.live());
  for (std::size_t i = 0; i < n; ++i)  // never the tombstones of removed surfels (SurfelMap::Remove)
    if (map.alive(i) && (options.all || map.weight[i] >= options.min_weight)) selected.push_back(i);

  SurfelPlyWriteResult stats;
  SurfelPlyData data;
  data.Resize(selected.size());
  std::vector<double> luminance;
  luminance.reserve(selected.size());
  for (std::size_t k = 0; k < selected.size(); ++k) {
    const std::size_t i = selected[k];
    data.x[k] = map.x[i];
    data.y[k] = map.y[i];
    data.z[k] = map.z[i];
    data.nx[k] = map.nx[i];
    data.ny[k] = map.ny[i];
    data.nz[k] = map.nz[i];
    data.radius[k] = map.radius[i];
    data.weight[k] = map.weight[i];
    data.last_seen[k] = map.last_seen[i];
    const HdrColour& c = map.colour[i];
    if (c.valid()) {
      const Eigen::Vector3f l = c.radiance();
      data.color_confidence[k] = static_cast<float>(c.confidence());
      data.radiance_r[k] = l.x();
      data.radiance_g[k] = l.y();
      data.radiance_b[k] = l.z();
      data.color_state[k] = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
      luminance.push_back(Luminance709(l.x(), l.y(), l.z()));
      ++stats.valid;
    } else {
      // c4 = 0 with an exposure recorded: always overexposed; c4 = 1 underexposed; a colour never observed
      // (all codes 0, which fusion does not produce) is written as underexposed: no light was measured.
      const bool over = c.overexposed();
      data.color_state[k] =
          static_cast<std::uint8_t>(over ? SurfelPlyColourState::kOverexposed : SurfelPlyColourState::kUnderexposed);
      data.exposure_min_ms[k] = static_cast<float>(c.shortest_exposure_ms());
      data.exposure_max_ms[k] = static_cast<float>(c.longest_exposure_ms());
      const std::uint8_t preview = over ? kOverPreview : kUnderPreview;
      data.red[k] = data.green[k] = data.blue[k] = preview;
      ++(over ? stats.overexposed : stats.underexposed);
    }
  }

  // Global tonemap: the chosen percentile of valid luminance maps to 1.
  stats.preview_scale = PercentileScale(luminance, options.preview_percentile);
  for (std::size_t k = 0; k < selected.size(); ++k) {
    if (data.color_state[k] != static_cast<std::uint8_t>(SurfelPlyColourState::kValid)) continue;
    data.red[k] = SrgbEncode8(data.radiance_r[k] * stats.preview_scale);
    data.green[k] = SrgbEncode8(data.radiance_g[k] * stats.preview_scale);
    data.blue[k] = SrgbEncode8(data.radiance_b[k] * stats.preview_scale);
  }
  stats.written = selected.size();
  data.comments = {"hdrslam surfel model (docs/formats.md \"Surfel PLY\")",
                   fmt::format("preview_scale {:.9g} (sRGB of clip(radiance x scale); the {:g}th percentile of "
                               "valid luminance maps to 1)",
                               stats.preview_scale, options.preview_percentile)};
  if (result) *result = stats;
  return data;
}

SurfelMap ToSurfelMap(const SurfelPlyData& data) {
  SurfelMap map;
  const std::size_t n = data.size();
  map.Reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    Surfel s;
    s.position = {data.x[i], data.y[i], data.z[i]};
    s.normal = {data.nx[i], data.ny[i], data.nz[i]};
    s.radius = data.radius[i];
    s.weight = data.weight[i];
    s.created = s.last_seen = data.last_seen[i];
    const auto state = static_cast<SurfelPlyColourState>(data.color_state[i]);
    if (state == SurfelPlyColourState::kValid) {
      s.colour = HdrColour::Valid({data.radiance_r[i], data.radiance_g[i], data.radiance_b[i]},
                                  data.color_confidence[i]);
    } else {  // hdr_colour.h: c2 shortest, c3 longest exposure, c4 = 1 always underexposed
      s.colour.c2 = LogCode16::Encode(data.exposure_min_ms[i]);
      s.colour.c3 = LogCode16::Encode(data.exposure_max_ms[i]);
      s.colour.c4 = state == SurfelPlyColourState::kUnderexposed ? 1 : 0;
    }
    map.Add(s);
  }
  return map;
}

void WriteSurfelPly(const std::filesystem::path& path, const SurfelPlyData& data) {
  const std::size_t n = data.size();
  for (const auto* v : {&data.y, &data.z, &data.nx, &data.ny, &data.nz, &data.radius, &data.weight,
                        &data.color_confidence, &data.radiance_r, &data.radiance_g, &data.radiance_b,
                        &data.exposure_min_ms, &data.exposure_max_ms})
    HDRSLAM_CHECK(v->size() == n, "{}: WriteSurfelPly: the arrays differ in size", path.string());
  for (const auto* v : {&data.red, &data.green, &data.blue, &data.color_state})
    HDRSLAM_CHECK(v->size() == n, "{}: WriteSurfelPly: the arrays differ in size", path.string());
  HDRSLAM_CHECK(data.last_seen.size() == n, "{}: WriteSurfelPly: the arrays differ in size", path.string());

  std::string header = "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& comment : data.comments) {
    HDRSLAM_CHECK(comment.find('\n') == std::string::npos, "WriteSurfelPly: a comment contains a line break");
    header += "comment " + comment + "\n";
  }
  for (const std::string& line : SurfelPlyPropertyLines(n)) header += line + "\n";
  header += "end_header\n";

  std::string bytes(header.size() + n * kRecordBytes, '\0');
  std::memcpy(bytes.data(), header.data(), header.size());
  char* out = bytes.data() + header.size();
  for (std::size_t i = 0; i < n; ++i, out += kRecordBytes) {
    const float floats_a[12] = {data.x[i],      data.y[i],          data.z[i],          data.nx[i],
                                data.ny[i],     data.nz[i],         data.radius[i],     data.weight[i],
                                data.color_confidence[i], data.radiance_r[i], data.radiance_g[i], data.radiance_b[i]};
    const std::uint8_t bytes_b[4] = {data.red[i], data.green[i], data.blue[i], data.color_state[i]};
    const float floats_c[2] = {data.exposure_min_ms[i], data.exposure_max_ms[i]};
    std::memcpy(out, floats_a, 48);
    std::memcpy(out + 48, bytes_b, 4);
    std::memcpy(out + 52, floats_c, 8);
    std::memcpy(out + 60, &data.last_seen[i], 4);
  }
  WriteFileAtomic(path, [&](const std::filesystem::path& temp) {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    file.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    file.close();
    if (!file) ThrowFileError(path, "write error (disk full?)");
  });
}

SurfelPlyWriteResult WriteSurfelPly(const std::filesystem::path& path, const SurfelMap& map,
                                    const SurfelPlyOptions& options) {
  SurfelPlyWriteResult result;
  const SurfelPlyData data = ToSurfelPlyData(map, options, &result);
  WriteSurfelPly(path, data);
  return result;
}

SurfelPlyData ReadSurfelPly(const std::filesystem::path& path) {
  CheckInputFile(path, "surfel PLY");
  std::error_code ec;
  const auto file_size = std::filesystem::file_size(path, ec);
  std::ifstream file(path, std::ios::binary);
  if (ec || !file) ThrowFileError(path, "cannot open surfel PLY");

  // Header: lines up to end_header; comments and obj_info are free, everything else must match exactly.
  SurfelPlyData data;
  std::vector<std::string> lines;  // the element and property lines
  int line_number = 0;
  const std::size_t pos = ReadBinaryPlyHeader(path, file, [&](const std::string& line, int number) {
    const std::size_t index = lines.size();
    lines.push_back(line);
    if (index == 0) {  // element vertex N
      std::istringstream in(line);
      std::string element, name;
      long long count = -1;
      std::string rest;
      if (!(in >> element >> name >> count) || element != "element" || name != "vertex" || count < 0 || (in >> rest))
        ThrowFileError(path, number, "expected 'element vertex N', got '" + Excerpt(line) + "'");
      // Before allocating: a corrupt count must not exhaust memory.
      if (static_cast<unsigned long long>(count) > file_size / kRecordBytes)
        ThrowFileError(path, number, fmt::format("truncated: {} vertices need {} bytes, the file has {} in all",
                                                 count, static_cast<unsigned long long>(count) * kRecordBytes,
                                                 file_size));
      data.Resize(static_cast<std::size_t>(count));
      return;
    }
    const std::vector<std::string> expected = SurfelPlyPropertyLines(data.size());
    if (index >= expected.size())
      ThrowFileError(path, number, "unexpected header line '" + line + "' (a surfel PLY has one element)");
    if (line != expected[index])
      ThrowFileError(path, number, "expected '" + expected[index] + "', got '" + Excerpt(line) + "' (the surfel PLY's "
                                   "properties are fixed, docs/formats.md \"Surfel PLY\")");
  }, &data.comments, &line_number);
  if (lines.size() != SurfelPlyPropertyLines(0).size())
    ThrowFileError(path, line_number, fmt::format("the header ends after {} of the {} element/property lines",
                                                  lines.size(), SurfelPlyPropertyLines(0).size()));

  const std::size_t n = data.size();
  const std::size_t available = file_size - pos;
  if (available != n * kRecordBytes)
    ThrowFileError(path, fmt::format("{}: {} vertices need {} bytes of data, the file has {}",
                                     available < n * kRecordBytes ? "truncated" : "trailing data", n,
                                     n * kRecordBytes, available));
  // The records in chunks, so a large model is not held twice (file bytes and decoded arrays).
  constexpr std::size_t kChunk = 1 << 16;
  std::string bytes;
  for (std::size_t begin = 0; begin < n; begin += kChunk) {
    const std::size_t count = std::min(kChunk, n - begin);
    bytes.resize(count * kRecordBytes);
    if (!file.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) ThrowFileError(path, "read error");
    const char* in = bytes.data();
    for (std::size_t i = begin; i < begin + count; ++i, in += kRecordBytes) {
      float a[12], c[2];
      std::uint8_t b[4];
      std::memcpy(a, in, 48);
      std::memcpy(b, in + 48, 4);
      std::memcpy(c, in + 52, 8);
      std::memcpy(&data.last_seen[i], in + 60, 4);
      // A NaN position or radius would pass through fusion's and the renderer's comparisons unnoticed.
      for (int k = 0; k < 12; ++k)
        if (!std::isfinite(a[k]))  // property line 1 + k names a[k]
          ThrowFileError(path, fmt::format("vertex {}: {} is {} (every float must be finite)", i,
                                           SurfelPlyPropertyLines(0)[1 + k].substr(15), a[k]));
      for (int k = 0; k < 2; ++k)
        if (!std::isfinite(c[k]))
          ThrowFileError(path, fmt::format("vertex {}: exposure_{}_ms is {} (every float must be finite)", i,
                                           k == 0 ? "min" : "max", c[k]));
      if (const std::string problem = VertexProblem(a); !problem.empty())
        ThrowFileError(path, fmt::format("vertex {}: {}", i, problem));
      data.x[i] = a[0];
      data.y[i] = a[1];
      data.z[i] = a[2];
      data.nx[i] = a[3];
      data.ny[i] = a[4];
      data.nz[i] = a[5];
      data.radius[i] = a[6];
      data.weight[i] = a[7];
      data.color_confidence[i] = a[8];
      data.radiance_r[i] = a[9];
      data.radiance_g[i] = a[10];
      data.radiance_b[i] = a[11];
      data.red[i] = b[0];
      data.green[i] = b[1];
      data.blue[i] = b[2];
      data.color_state[i] = b[3];
      if (b[3] > 2) ThrowFileError(path, fmt::format("vertex {}: color_state {} is not 0, 1 or 2", i, b[3]));
      data.exposure_min_ms[i] = c[0];
      data.exposure_max_ms[i] = c[1];
    }
  }
  return data;
}

}  // namespace hdrslam
