// PLY reading and writing: a small header parser and a value reader per encoding, enough for scene meshes.
#include "hdrslam/io/ply.h"

#include <spdlog/fmt/fmt.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(const std::string& name, PlyType* type) {
  static const std::pair<const char*, PlyType> kNames[] = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [n, t] : kNames)
    if (name == n) {
      *type = t;
      return true;
    }
  return false;
}

bool IsInteger(PlyType type) { return type != PlyType::kFloat32 && type != PlyType::kFloat64; }

std::size_t SizeOf(PlyType type) {
  switch (type) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 1;
}

// The range of an integer type; an ascii value outside it is as wrong as a binary file could not hold it.
std::pair<double, double> RangeOf(PlyType type) {
  switch (type) {
    case PlyType::kInt8: return {-128.0, 127.0};
    case PlyType::kUint8: return {0.0, 255.0};
    case PlyType::kInt16: return {-32768.0, 32767.0};
    case PlyType::kUint16: return {0.0, 65535.0};
    case PlyType::kInt32: return {-2147483648.0, 2147483647.0};
    case PlyType::kUint32: return {0.0, 4294967295.0};
    default: return {-HUGE_VAL, HUGE_VAL};
  }
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // the item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> properties;
};

// Sequential access to the element data, one value at a time, in either encoding.
class ValueReader {
 public:
  ValueReader(const fs::path& path, const std::string& data, std::size_t offset, bool binary, int first_line)
      : path_(path), data_(data), pos_(offset), binary_(binary), line_(first_line - 1) {}

  // Ascii: each element instance is one line.
  void BeginInstance() {
    if (binary_) return;
    std::string line;
    do {
      if (pos_ >= data_.size()) Fail("unexpected end of file (fewer elements than the header declares)");
      const std::size_t end = data_.find('\n', pos_);
      line = data_.substr(pos_, end == std::string::npos ? std::string::npos : end - pos_);
      pos_ = end == std::string::npos ? data_.size() : end + 1;
      ++line_;
      if (!line.empty() && line.back() == '\r') line.pop_back();
    } while (line.find_first_not_of(" \t") == std::string::npos);
    tokens_.clear();
    std::istringstream in(line);
    for (std::string token; in >> token;) tokens_.push_back(token);
    next_token_ = 0;
  }
  void EndInstance() {
    if (!binary_ && next_token_ != tokens_.size())
      Fail(fmt::format("{} values on the line, expected {}", tokens_.size(), next_token_));
  }

  double Read(PlyType type) {
    if (binary_) return ReadBinary(type);
    if (next_token_ >= tokens_.size()) Fail("too few values on the line");
    const std::string& token = tokens_[next_token_++];
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') Fail(fmt::format("'{}' is not a number", Excerpt(token)));
    if (IsInteger(type) && value != std::floor(value)) Fail(fmt::format("'{}' is not an integer", Excerpt(token)));
    if (IsInteger(type) && (value < RangeOf(type).first || value > RangeOf(type).second))
      Fail(fmt::format("'{}' is out of range for its integer type", Excerpt(token)));
    return type == PlyType::kFloat32 ? static_cast<float>(value) : value;  // the value a binary file would hold
  }

  [[noreturn]] void Fail(const std::string& message) const {
    ThrowFileError(path_, binary_ ? 0 : line_, message);
  }
  std::size_t remaining() const { return data_.size() - std::min(pos_, data_.size()); }

 private:
  template <typename T>
  T Load() {
    if (pos_ + sizeof(T) > data_.size()) Fail("unexpected end of binary data (truncated file)");
    std::array<char, sizeof(T)> bytes;
    std::memcpy(bytes.data(), data_.data() + pos_, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) std::reverse(bytes.begin(), bytes.end());
    pos_ += sizeof(T);
    T value;
    std::memcpy(&value, bytes.data(), sizeof(T));
    return value;
  }
  double ReadBinary(PlyType type) {
    switch (type) {
      case PlyType::kInt8: return Load<std::int8_t>();
      case PlyType::kUint8: return Load<std::uint8_t>();
      case PlyType::kInt16: return Load<std::int16_t>();
      case PlyType::kUint16: return Load<std::uint16_t>();
      case PlyType::kInt32: return Load<std::int32_t>();
      case PlyType::kUint32: return Load<std::uint32_t>();
      case PlyType::kFloat32: return Load<float>();
      case PlyType::kFloat64: return Load<double>();
    }
    return 0.0;
  }

  const fs::path& path_;
  const std::string& data_;
  std::size_t pos_;
  bool binary_;
  int line_;
  std::vector<std::string> tokens_;
  std::size_t next_token_ = 0;
};

}  // namespace

PlyMesh ReadPlyMesh(const fs::path& path) {
  CheckInputFile(path, "PLY file");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string data = buffer.str();

  // Header: lines up to and including "end_header".
  std::size_t pos = 0;
  int line_number = 0;
  bool binary = false, have_format = false, ended = false;
  std::vector<PlyElement> elements;
  while (pos < data.size() && !ended) {
    const std::size_t end = data.find('\n', pos);
    if (end == std::string::npos) break;
    std::string line = data.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (line_number == 1) {
      if (keyword != "ply") ThrowFileError(path, 1, "not a PLY file (first line must be 'ply')");
      continue;
    }
    if (keyword.empty() || keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      std::string format, version;
      words >> format >> version;
      if (format == "ascii") binary = false;
      else if (format == "binary_little_endian") binary = true;
      else ThrowFileError(path, line_number, fmt::format("unsupported PLY format '{}'", Excerpt(format)));
      have_format = true;
    } else if (keyword == "element") {
      PlyElement element;
      if (!(words >> element.name >> element.count) || element.count < 0)
        ThrowFileError(path, line_number, "malformed element line (expected 'element NAME COUNT')");
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty()) ThrowFileError(path, line_number, "property before any element");
      PlyProperty property;
      std::string type;
      words >> type;
      if (type == "list") {
        std::string count_type, item_type;
        words >> count_type >> item_type >> property.name;
        property.is_list = true;
        if (!ParseType(count_type, &property.count_type) || !IsInteger(property.count_type) ||
            !ParseType(item_type, &property.type))
          ThrowFileError(path, line_number, fmt::format("bad list property types '{} {}'", Excerpt(count_type), Excerpt(item_type)));
      } else {
        words >> property.name;
        if (!ParseType(type, &property.type))
          ThrowFileError(path, line_number, fmt::format("unknown property type '{}'", Excerpt(type)));
      }
      if (property.name.empty()) ThrowFileError(path, line_number, "property without a name");
      elements.back().properties.push_back(property);
    } else if (keyword == "end_header") {
      ended = true;
    } else {
      ThrowFileError(path, line_number, fmt::format("unknown header keyword '{}'", Excerpt(keyword)));
    }
  }
  if (!ended) ThrowFileError(path, "PLY header has no 'end_header'");
  if (!have_format) ThrowFileError(path, "PLY header has no 'format' line");

  PlyMesh mesh;
  bool have_vertices = false;
  ValueReader reader(path, data, pos, binary, line_number + 1);
  for (const PlyElement& element : elements) {
    int xyz[3] = {-1, -1, -1};
    int indices = -1;
    for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
      const PlyProperty& property = element.properties[p];
      for (int k = 0; k < 3; ++k)
        if (!property.is_list && property.name == std::string(1, static_cast<char>('x' + k))) xyz[k] = p;
      if (property.is_list && (property.name == "vertex_indices" || property.name == "vertex_index")) indices = p;
    }
    const bool is_vertex = element.name == "vertex";
    const bool is_face = element.name == "face";
    // The declared count is checked against the bytes that follow before anything is allocated or looped over:
    // a binary instance takes at least the sizes of its scalars and list counts, an ascii one a line.
    std::size_t min_bytes = 0;
    for (const PlyProperty& property : element.properties)
      min_bytes += SizeOf(property.is_list ? property.count_type : property.type);
    if (element.count > 0 && min_bytes == 0 && binary)
      ThrowFileError(path, fmt::format("element '{}' has {} instances but no properties", Excerpt(element.name),
                                       element.count));
    if (!binary) min_bytes = 2;  // a value and a newline (the last line may lack it)
    if (static_cast<std::uint64_t>(element.count) > (reader.remaining() + 1) / std::max<std::size_t>(min_bytes, 1))
      ThrowFileError(path, fmt::format("element '{}' declares {} instances, more than the {} bytes after the header "
                                       "can hold (truncated file?)",
                                       Excerpt(element.name), element.count, reader.remaining()));
    if (is_vertex) {
      if (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0) ThrowFileError(path, "element 'vertex' lacks x, y or z");
      mesh.vertices.reserve(static_cast<std::size_t>(element.count));
      have_vertices = true;
    }
    if (is_face && indices < 0) ThrowFileError(path, "element 'face' has no 'vertex_indices' list");
    if (is_face && !IsInteger(element.properties[indices].type))
      ThrowFileError(path, "face vertex indices must be integers");
    std::vector<int> polygon;
    for (std::int64_t i = 0; i < element.count; ++i) {
      reader.BeginInstance();
      Eigen::Vector3d vertex(0, 0, 0);
      for (int p = 0; p < static_cast<int>(element.properties.size()); ++p) {
        const PlyProperty& property = element.properties[p];
        if (!property.is_list) {
          const double value = reader.Read(property.type);
          for (int k = 0; k < 3; ++k)
            if (is_vertex && p == xyz[k]) vertex[k] = value;
          continue;
        }
        const double count = reader.Read(property.count_type);
        if (count < 0) reader.Fail("negative list length");
        polygon.clear();
        const bool keep = is_face && p == indices;  // the values of other lists are read and dropped
        for (double k = 0; k < count; ++k) {
          const double value = reader.Read(property.type);
          if (!keep) continue;
          if (value < 0) reader.Fail(fmt::format("face {} has a negative vertex index {}", i, value));
          if (value > std::numeric_limits<int>::max())  // the mesh's index type
            reader.Fail(fmt::format("face {} has a vertex index {} beyond the int range", i, value));
          polygon.push_back(static_cast<int>(value));
        }
        if (is_face && p == indices) {
          if (polygon.size() < 3) reader.Fail(fmt::format("face {} has {} vertices (at least 3 needed)", i, polygon.size()));
          for (std::size_t k = 1; k + 1 < polygon.size(); ++k)
            mesh.triangles.push_back({polygon[0], polygon[k], polygon[k + 1]});
        }
      }
      reader.EndInstance();
      if (is_vertex) {
        if (!vertex.allFinite()) reader.Fail(fmt::format("vertex {} is not finite", i));
        mesh.vertices.push_back(vertex);
      }
    }
  }
  if (!have_vertices) ThrowFileError(path, "PLY file has no 'vertex' element");
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int index : mesh.triangles[t])
      if (index >= static_cast<int>(mesh.vertices.size()))
        ThrowFileError(path, fmt::format("a face references vertex {} but there are only {} vertices", index,
                                         mesh.vertices.size()));
  return mesh;
}

void WritePlyMesh(const fs::path& path, const PlyMesh& mesh, PlyEncoding encoding) {
  for (const Eigen::Vector3d& v : mesh.vertices)
    if (!v.allFinite()) ThrowFileError(path, "refusing to write: a vertex is not finite");
  for (const auto& triangle : mesh.triangles)
    for (int index : triangle)
      if (index < 0 || index >= static_cast<int>(mesh.vertices.size()))
        ThrowFileError(path, fmt::format("refusing to write: face index {} out of range", index));
  const bool binary = encoding == PlyEncoding::kBinaryLittleEndian;
  std::string out = fmt::format(
      "ply\nformat {} 1.0\ncomment written by hdrslam\nelement vertex {}\nproperty float x\nproperty float y\n"
      "property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
      binary ? "binary_little_endian" : "ascii", mesh.vertices.size(), mesh.triangles.size());
  auto put = [&out](auto value) {
    std::array<char, sizeof(value)> bytes;
    std::memcpy(bytes.data(), &value, sizeof(value));
    if constexpr (std::endian::native == std::endian::big) std::reverse(bytes.begin(), bytes.end());
    out.append(bytes.data(), bytes.size());
  };
  for (const Eigen::Vector3d& v : mesh.vertices) {
    if (binary)
      for (int k = 0; k < 3; ++k) put(static_cast<float>(v[k]));
    else
      out += fmt::format("{} {} {}\n", static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z()));
  }
  for (const auto& t : mesh.triangles) {
    if (binary) {
      put(static_cast<std::uint8_t>(3));
      for (int index : t) put(static_cast<std::int32_t>(index));
    } else {
      out += fmt::format("3 {} {} {}\n", t[0], t[1], t[2]);
    }
  }
  WriteTextFileAtomic(path, out);
}

std::size_t ReadBinaryPlyHeader(const std::filesystem::path& path, std::istream& file,
                                const std::function<void(const std::string&, int)>& on_line,
                                std::vector<std::string>* comments, int* last_line) {
  std::size_t bytes = 0;
  int line_number = 0;
  for (std::string line;;) {
    if (line_number > 10000 || !std::getline(file, line) || file.eof())
      ThrowFileError(path, "not a PLY file: no end_header line");
    bytes += line.size() + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_number == 1) {
      if (line != "ply") ThrowFileError(path, 1, "not a PLY file (the first line is not 'ply')");
    } else if (line_number == 2) {
      if (line != "format binary_little_endian 1.0")
        ThrowFileError(path, 2, "expected 'format binary_little_endian 1.0', got '" + Excerpt(line) + "'");
    } else if (line.rfind("comment", 0) == 0) {
      comments->push_back(line.size() > 8 ? line.substr(8) : std::string());
    } else if (line.rfind("obj_info", 0) == 0) {
      continue;
    } else if (line == "end_header") {
      break;
    } else {
      on_line(line, line_number);
    }
  }
  *last_line = line_number;
  return bytes;
}

}  // namespace hdrslam
