// YAML files (camera.yaml, scene files) through yaml-cpp: one place that parses the text, turns every parser
// failure into hdrslam::Error naming the file and line, and reads values typed as cv::FileStorage types them, so
// that the files FileStorage writes (WriteCameraYaml, WriteSceneYaml) read back unchanged. FileStorage does not
// read them: OpenCV 4.6's parser loops forever on some malformed input (docs/hardening.md "Findings").
// Internal to the readers in lib/ (not installed: yaml-cpp is a private dependency).
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <opencv2/core/persistence.hpp>
#include <optional>
#include <string>
#include <vector>

namespace hdrslam {

// One parsed file. Typing as cv::FileStorage's (docs/formats.md, Conventions, "YAML files"): a plain scalar that
// reads as a decimal number is a number, an integer when it has no '.' and no exponent; any scalar reads as a
// string (a quoted one only as a string); a key without a value is absent. OpenCV writes the strings null, Null
// and NULL unquoted, which YAML reads as null: such a null (or ~) reads as its text.
class YamlFile {
 public:
  // Reads and parses `path`; throws hdrslam::Error naming the file (and the line) when it is missing, is not YAML,
  // or its document is not a map of keys.
  explicit YamlFile(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  const YAML::Node& root() const { return root_; }

  bool IsAbsent(const YAML::Node& node) const;                 // missing, or a key without a value
  std::optional<std::string> Text(const YAML::Node& node) const;  // a scalar's text; nullopt for lists and maps
  std::optional<double> Number(const YAML::Node& node) const;     // also .inf and .nan (callers check finiteness)
  bool IsInteger(const YAML::Node& node) const;                    // a number without '.' or exponent
  static int Line(const YAML::Node& node);                         // 1-based; 0 when yaml-cpp has no mark
  [[noreturn]] void Fail(int line, const std::string& message) const;  // "FILE:LINE: message"

 private:
  std::filesystem::path path_;
  std::string text_;  // what yaml-cpp parsed (its marks index it)
  YAML::Node root_;
};

// One map of a file: knows where it is ("shapes[2] (desk)") and, when given, which keys it may hold. Every
// message names the file, the line and the place.
class YamlMap {
 public:
  // Throws when `node` is no map, a key is not a string, a key repeats, or (`allowed` not empty) is unknown.
  YamlMap(const YamlFile& file, const YAML::Node& node, std::string where,
          std::initializer_list<const char*> allowed = {});

  [[noreturn]] void Fail(const std::string& message) const;  // at the map's line (none for the document)
  [[noreturn]] void FailKey(const char* key, const std::string& message) const;  // at the key's line
  const std::string& where() const { return where_; }
  const YamlFile& file() const { return file_; }

  bool Has(const char* key) const;  // present with a value
  YAML::Node Node(const char* key) const;  // throws when absent
  double Number(const char* key) const;    // finite
  double Number(const char* key, double fallback) const { return Has(key) ? Number(key) : fallback; }
  int Int(const char* key) const;
  std::string String(const char* key) const;
  std::optional<std::string> OptionalString(const char* key) const {
    return Has(key) ? std::optional<std::string>(String(key)) : std::nullopt;
  }
  bool Bool(const char* key, bool fallback) const;  // 0, 1, true, false
  std::vector<double> Numbers(const char* key, int count) const;  // a list of `count` finite numbers
  template <int N>
  Eigen::Matrix<double, N, 1> Vector(const char* key) const {
    const std::vector<double> values = Numbers(key, N);
    return Eigen::Map<const Eigen::Matrix<double, N, 1>>(values.data());
  }
  Eigen::Vector3d Vec3(const char* key, const Eigen::Vector3d& fallback) const {
    return Has(key) ? Vector<3>(key) : fallback;
  }
  std::vector<YAML::Node> Sequence(const char* key) const;  // a list; absent = empty
  // The string value of `key` of `node` if it is a map that has one, else "": names a map in messages before
  // the map is checked.
  static std::string PeekString(const YamlFile& file, const YAML::Node& node, const char* key);

 private:
  struct Entry {
    YAML::Node key, value;
  };
  std::string Prefix() const { return where_.empty() ? "" : where_ + ": "; }
  const Entry* Find(const char* key) const;

  const YamlFile& file_;
  YAML::Node node_;
  std::string where_;
  std::map<std::string, Entry> entries_;
};

// Writes a string value the way both FileStorage and YAML read back exactly: double-quoted, escaped by us.
// FileStorage's own quoting writes 'q', "dq", "trail " and null unquoted or with quotes YAML takes for syntax,
// and its operator<< takes a string beginning with '[' or '{' for the start of a list or map.
void WriteYamlString(cv::FileStorage& out, const char* key, const std::string& value);

}  // namespace hdrslam
